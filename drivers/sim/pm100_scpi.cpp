// The SCPI command interpreter of the simulated PM100 meter (pm100_scpi.hpp): header patterns
// with long / short mnemonics, optional nodes and numeric channel suffixes, the commands of the
// real meters, and the error queue.
#include "gonio/sim/pm100_scpi.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>

#include "gonio/drivers/pm100.hpp"
#include "gonio/drivers/scpi.hpp"

namespace gonio::sim {

namespace {

// SCPI error codes the meter reports.
constexpr int kCommandError = -100;
constexpr int kDataTypeError = -104;
constexpr int kMissingParameter = -109;
constexpr int kUndefinedHeader = -113;
constexpr int kSuffixOutOfRange = -114;
constexpr int kIllegalParameter = -224;
constexpr int kDataOutOfRange = -222;
constexpr int kDataStale = -230;
constexpr int kQueueOverflow = -350;
constexpr int kInputOverrun = -363;
constexpr int kQueryInterrupted = -410;

// One node of a SCPI header pattern such as "SENSe#:CORRection:WAVelength".
struct Node {
  std::string long_form;   // upper-cased
  std::string short_form;  // the upper-case letters of the pattern
  bool optional = false;
  bool suffix = false;
};

std::vector<Node> parse_pattern(std::string_view pattern) {
  std::vector<Node> nodes;
  std::size_t i = 0;
  while (i < pattern.size()) {
    bool optional = false;
    if (pattern[i] == '[') {
      optional = true;
      ++i;
    }
    if (i < pattern.size() && pattern[i] == ':') ++i;
    Node n;
    n.optional = optional;
    while (i < pattern.size() && std::isalpha(static_cast<unsigned char>(pattern[i]))) {
      const char c = pattern[i++];
      if (std::isupper(static_cast<unsigned char>(c))) n.short_form += c;
      n.long_form += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    }
    if (i < pattern.size() && pattern[i] == '#') {
      n.suffix = true;
      ++i;
    }
    if (i < pattern.size() && pattern[i] == ']') ++i;
    nodes.push_back(std::move(n));
  }
  return nodes;
}

struct Token {
  std::string mnemonic;  // upper-cased
  std::optional<int> suffix;
};

// Matches header tokens against pattern nodes; records the (single) numeric suffix.
bool match(const std::vector<Token>& tokens, std::size_t t, const std::vector<Node>& nodes,
           std::size_t n, std::optional<int>& suffix) {
  if (n == nodes.size()) return t == tokens.size();
  const Node& node = nodes[n];
  if (t < tokens.size()) {
    const Token& tok = tokens[t];
    const bool name_ok = tok.mnemonic == node.long_form || tok.mnemonic == node.short_form;
    if (name_ok && (node.suffix || !tok.suffix)) {
      std::optional<int> s = suffix;
      if (tok.suffix) s = tok.suffix;
      if (match(tokens, t + 1, nodes, n + 1, s)) {
        suffix = s;
        return true;
      }
    }
  }
  return node.optional && match(tokens, t, nodes, n + 1, suffix);
}

std::string upper(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim_view(std::string_view s) {
  return drivers::scpi::trim(s);
}

enum class Op {
  Idn,
  Cls,
  Rst,
  Opc,
  Wai,
  SystErr,
  SystSensIdn,
  MeasPow,
  MeasCurr,
  ConfPow,
  Init,
  Fetch,
  Read,
  Range,
  RangeAuto,
  Wavelength,
  Averaging,
  ZeroInit,
  ZeroState,
  ZeroMagnitude
};

struct Command {
  Op op;
  bool query_allowed;
  bool set_allowed;
  std::vector<Node> nodes;
};

struct CommandSpec {
  const char* pattern;
  Op op;
  bool query;
  bool set;
};

const CommandSpec kCommands[] = {
    {"SYSTem:ERRor[:NEXT]", Op::SystErr, true, false},
    {"SYSTem:SENSor#:IDN", Op::SystSensIdn, true, false},
    {"MEASure#[:SCALar]:POWer", Op::MeasPow, true, false},
    {"MEASure#[:SCALar]:CURRent[:DC]", Op::MeasCurr, true, false},
    {"CONFigure#[:SCALar]:POWer", Op::ConfPow, false, true},
    {"INITiate#[:IMMediate]", Op::Init, false, true},
    {"FETCh#", Op::Fetch, true, false},
    {"READ#", Op::Read, true, false},
    {"SENSe#:POWer[:DC]:RANGe[:UPPer]", Op::Range, true, true},
    {"SENSe#:POWer[:DC]:RANGe:AUTO", Op::RangeAuto, true, true},
    {"SENSe#:CORRection:WAVelength", Op::Wavelength, true, true},
    {"SENSe#:AVERage[:COUNt]", Op::Averaging, true, true},
    {"SENSe#:CORRection:COLLect:ZERO[:INITiate]", Op::ZeroInit, false, true},
    {"SENSe#:CORRection:COLLect:ZERO:STATe", Op::ZeroState, true, false},
    {"SENSe#:CORRection:COLLect:ZERO:MAGNitude", Op::ZeroMagnitude, true, false},
};

}  // namespace

Pm100Scpi::Pm100Scpi(const Pm100SimConfig& config, Pm100Physics& physics)
    : config_(config), physics_(physics) {
  reset();
}

void Pm100Scpi::reset() {
  errors_.clear();
  output_.clear();
  fetched_.assign(static_cast<std::size_t>(config_.channels), std::nullopt);
  reset_requested_ = false;
}

void Pm100Scpi::trigger() {
  for (std::size_t c = 0; c < fetched_.size(); ++c) fetched_[c] = physics_.measure(c);
}

void Pm100Scpi::input_overrun() {
  push_error(kInputOverrun, "Input buffer overrun");
}

bool Pm100Scpi::take_reset_request() {
  const bool requested = reset_requested_;
  reset_requested_ = false;
  return requested;
}

void Pm100Scpi::push_error(int code, std::string_view text) {
  if (errors_.size() >= config_.error_queue_size) {
    errors_.back() = {kQueueOverflow, "Queue overflow"};
    return;
  }
  errors_.emplace_back(code, std::string(text));
}

void Pm100Scpi::answer(std::string text) {
  if (!output_.empty()) output_ += ';';
  output_ += text;
}

void Pm100Scpi::answer_number(double value) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9E", value);
  answer(buf);
}

void Pm100Scpi::execute_message(std::string_view message) {
  if (!output_.empty()) {
    // A new message while an answer was still unread discards the answer.
    push_error(kQueryInterrupted, "Query INTERRUPTED");
    output_.clear();
  }
  std::size_t start = 0;
  while (start <= message.size()) {
    std::size_t end = message.find_first_of(";\n", start);
    if (end == std::string_view::npos) end = message.size();
    const auto command = trim_view(message.substr(start, end - start));
    if (!command.empty()) execute(command);
    start = end + 1;
  }
  if (!output_.empty()) output_ += '\n';
}

void Pm100Scpi::execute(std::string_view command) {
  static const std::vector<Command> table = [] {
    std::vector<Command> t;
    for (const auto& spec : kCommands)
      t.push_back({spec.op, spec.query, spec.set, parse_pattern(spec.pattern)});
    return t;
  }();

  const std::size_t space = command.find_first_of(" \t");
  std::string_view header = command.substr(0, space);
  const std::string_view argument =
      space == std::string_view::npos ? std::string_view() : trim_view(command.substr(space));
  const bool query = !header.empty() && header.back() == '?';
  if (query) header.remove_suffix(1);

  // Common commands.
  if (!header.empty() && header.front() == '*') {
    const std::string h = upper(header);
    if (h == "*IDN" && query) {
      answer(config_.identity.manufacturer + "," + config_.identity.product + "," +
             config_.identity.serial + "," + config_.firmware);
    } else if (h == "*CLS" && !query) {
      errors_.clear();
    } else if (h == "*RST" && !query) {
      // The power-up state, but the error queue stays; the device resets its transfer state.
      physics_.reset();
      output_.clear();
      fetched_.assign(fetched_.size(), std::nullopt);
      reset_requested_ = true;
    } else if (h == "*OPC") {
      if (query) answer("1");
    } else if (h == "*WAI" && !query) {
    } else {
      push_error(kUndefinedHeader, "Undefined header");
    }
    return;
  }

  std::vector<Token> tokens;
  if (!header.empty() && header.front() == ':') header.remove_prefix(1);
  while (true) {
    const std::size_t colon = header.find(':');
    const std::string_view part = header.substr(0, colon);
    std::size_t digits = part.size();
    while (digits > 0 && std::isdigit(static_cast<unsigned char>(part[digits - 1]))) --digits;
    Token tok;
    tok.mnemonic = upper(part.substr(0, digits));
    if (tok.mnemonic.empty()) {
      push_error(kCommandError, "Command error");
      return;
    }
    if (digits < part.size()) {
      if (part.size() - digits > 2) {
        push_error(kSuffixOutOfRange, "Header suffix out of range");
        return;
      }
      tok.suffix = std::stoi(std::string(part.substr(digits)));
    }
    tokens.push_back(std::move(tok));
    if (colon == std::string_view::npos) break;
    header.remove_prefix(colon + 1);
  }

  const Command* found = nullptr;
  std::optional<int> suffix;
  for (const auto& c : table) {
    std::optional<int> s;
    if (match(tokens, 0, c.nodes, 0, s)) {
      found = &c;
      suffix = s;
      break;
    }
  }
  if (!found || (query && !found->query_allowed) || (!query && !found->set_allowed)) {
    push_error(kUndefinedHeader, "Undefined header");
    return;
  }
  const int channel_number = suffix.value_or(1);
  if (channel_number < 1 || channel_number > config_.channels) {
    push_error(kSuffixOutOfRange, "Header suffix out of range");
    return;
  }
  const auto c = static_cast<std::size_t>(channel_number - 1);
  std::optional<double>& fetched = fetched_[c];

  auto number_argument = [&]() -> std::optional<double> {
    if (argument.empty()) {
      push_error(kMissingParameter, "Missing parameter");
      return std::nullopt;
    }
    const auto v = drivers::scpi::try_parse_number(argument);
    if (!v) push_error(kDataTypeError, "Data type error");
    return v;
  };

  switch (found->op) {
    case Op::SystErr:
      if (errors_.empty()) {
        answer("+0,\"No error\"");
      } else {
        const auto [code, text] = errors_.front();
        errors_.erase(errors_.begin());
        answer(std::to_string(code) + ",\"" + text + "\"");
      }
      break;
    case Op::SystSensIdn:
      answer(config_.sensor_idn);
      break;
    case Op::MeasPow:
      answer_number(physics_.measure(c));
      break;
    case Op::MeasCurr: {
      const double p = physics_.measure(c);
      answer_number(std::fabs(p) >= drivers::pm100::kOverRange ? p
                                                               : p * config_.responsivity_a_per_w);
      break;
    }
    case Op::ConfPow:
      break;
    case Op::Init:
      fetched = physics_.measure(c);
      break;
    case Op::Fetch:
      if (!fetched) {
        push_error(kDataStale, "Data corrupt or stale");
        break;
      }
      answer_number(*fetched);
      break;
    case Op::Read:
      fetched = physics_.measure(c);
      answer_number(*fetched);
      break;
    case Op::Range:
      if (query) {
        answer_number(physics_.range(c));
      } else if (const auto v = number_argument()) {
        if (!physics_.set_range(c, *v)) push_error(kDataOutOfRange, "Data out of range");
      }
      break;
    case Op::RangeAuto:
      if (query) {
        answer(physics_.auto_range(c) ? "1" : "0");
      } else {
        const std::string a = upper(argument);
        if (a == "ON" || a == "1") {
          physics_.set_auto_range(c, true);
        } else if (a == "OFF" || a == "0") {
          physics_.set_auto_range(c, false);
        } else {
          push_error(argument.empty() ? kMissingParameter : kIllegalParameter,
                     argument.empty() ? "Missing parameter" : "Illegal parameter value");
        }
      }
      break;
    case Op::Wavelength:
      if (query) {
        answer_number(physics_.wavelength(c));
      } else if (const auto v = number_argument()) {
        if (!physics_.set_wavelength(c, *v)) push_error(kDataOutOfRange, "Data out of range");
      }
      break;
    case Op::Averaging:
      if (query) {
        answer(std::to_string(physics_.averaging(c)));
      } else if (const auto v = number_argument()) {
        if (!physics_.set_averaging(c, *v)) push_error(kDataOutOfRange, "Data out of range");
      }
      break;
    case Op::ZeroInit:
      physics_.start_zero(c);
      break;
    case Op::ZeroState: {
      const bool running = physics_.zeroing(c);
      answer(std::to_string(running ? 1 - config_.zero_idle_value : config_.zero_idle_value));
      break;
    }
    case Op::ZeroMagnitude:
      answer_number(physics_.zero_offset(c));
      break;
    default:
      push_error(kUndefinedHeader, "Undefined header");
      break;
  }
}

}  // namespace gonio::sim
