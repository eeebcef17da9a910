// Text placed in XML, HTML or SVG markup: the one escaping routine of the output layer (every
// exporter's XML, the plot's SVG and the report's HTML use it), and comment bodies.
#pragma once

#include <string>
#include <string_view>

namespace gonio::output {

// `s` with <, >, & and " as entities: safe as element text and inside a double-quoted attribute.
std::string markup_escape(std::string_view s);

// `s` fit for the body of an XML comment, which may not hold "--": every "--" becomes "- -".
std::string markup_comment_text(std::string s);

}  // namespace gonio::output
