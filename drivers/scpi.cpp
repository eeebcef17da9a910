// SCPI answers parsed strictly (numbers, *IDN?, SYST:ERR? entries) and the SCPI client that
// writes commands, reads answers and turns the instrument's error queue into DeviceError.
#include "gonio/drivers/scpi.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace gonio::drivers::scpi {
namespace {

[[noreturn]] void protocol_error(std::string_view device, const std::string& what) {
  throw DeviceError(DeviceError::Kind::Protocol, std::string(device) + ": " + what);
}

bool is_digit(char c) {
  return c >= '0' && c <= '9';
}
bool is_blank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

// Quotes a device answer for an error message, bounded and with control bytes escaped.
std::string quoted(std::string_view text) {
  std::string out = "\"";
  const std::size_t limit = 60;
  for (std::size_t i = 0; i < text.size() && i < limit; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7F && c != '"') {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (text.size() > limit) out += "...";
  return out + "\"";
}

// SCPI's NaN representation (9.91E37); +/-9.9E37 stand for +/- infinity (over range).
constexpr double kScpiNan = 9.91e37;

}  // namespace

std::string_view trim(std::string_view text) {
  while (!text.empty() && is_blank(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_blank(text.back())) text.remove_suffix(1);
  return text;
}

std::optional<double> try_parse_number(std::string_view text) {
  text = trim(text);
  if (text.empty() || text.size() > 64) return std::nullopt;
  // Grammar check first: [+-] (digits [. digits*] | . digits) [(e|E) [+-] digits].
  std::size_t i = 0;
  const bool negative = text[0] == '-';
  if (text[0] == '+' || text[0] == '-') ++i;
  const std::size_t mantissa_start = i;
  std::size_t digits = 0;
  while (i < text.size() && is_digit(text[i])) ++i, ++digits;
  if (i < text.size() && text[i] == '.') {
    ++i;
    while (i < text.size() && is_digit(text[i])) ++i, ++digits;
  }
  if (digits == 0) return std::nullopt;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    if (i < text.size() && (text[i] == '+' || text[i] == '-')) ++i;
    std::size_t exp_digits = 0;
    while (i < text.size() && is_digit(text[i])) ++i, ++exp_digits;
    if (exp_digits == 0) return std::nullopt;
  }
  if (i != text.size()) return std::nullopt;
  double value = 0;
  const char* first = text.data() + mantissa_start;
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || !std::isfinite(value)) return std::nullopt;
  if (negative) value = -value;
  if (std::fabs(value) == kScpiNan) return std::nullopt;
  return value;
}

double parse_number(std::string_view text, std::string_view device) {
  if (const auto v = try_parse_number(text)) return *v;
  protocol_error(device, "expected a number, got " + quoted(trim(text)));
}

long long parse_integer(std::string_view text, std::string_view device) {
  const double v = parse_number(text, device);
  if (v != std::floor(v) || std::fabs(v) > 9.0e15)
    protocol_error(device, "expected an integer, got " + quoted(text));
  return static_cast<long long>(v);
}

Identity parse_idn(std::string_view text, std::string_view device) {
  const std::string_view all = trim(text);
  std::string_view fields[4];
  std::size_t count = 0;
  std::string_view rest = all;
  while (true) {
    const std::size_t comma = rest.find(',');
    if (count == 4) protocol_error(device, "*IDN? answer has more than 4 fields: " + quoted(all));
    fields[count++] = trim(rest.substr(0, comma));
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  if (count != 4)
    protocol_error(device, "*IDN? answer has " + std::to_string(count) +
                               " fields instead of 4: " + quoted(all));
  for (const auto f : all)
    if (static_cast<unsigned char>(f) < 0x20 || static_cast<unsigned char>(f) >= 0x7F)
      protocol_error(device, "*IDN? answer contains control bytes: " + quoted(all));
  if (fields[0].empty() || fields[1].empty())
    protocol_error(device, "*IDN? answer lacks manufacturer or model: " + quoted(all));
  return {std::string(fields[0]), std::string(fields[1]), std::string(fields[2]),
          std::string(fields[3])};
}

ErrorEntry parse_error(std::string_view text, std::string_view device) {
  const std::string_view all = trim(text);
  const std::size_t comma = all.find(',');
  const auto code = try_parse_number(all.substr(0, comma));
  if (!code || *code != std::floor(*code) || std::fabs(*code) > 1e6)
    protocol_error(device, "malformed SYST:ERR? answer " + quoted(all));
  ErrorEntry e;
  e.code = static_cast<int>(*code);
  if (comma != std::string_view::npos) {
    std::string_view msg = trim(all.substr(comma + 1));
    if (msg.size() >= 2 && msg.front() == '"' && msg.back() == '"')
      msg = msg.substr(1, msg.size() - 2);
    e.message = std::string(msg.substr(0, 200));
  }
  return e;
}

std::string format_number(double value) {
  if (!std::isfinite(value)) throw Error("cannot send a non-finite number to an instrument");
  char buf[32];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, value);
  if (ec != std::errc()) throw Error("cannot format a number for an instrument");
  return std::string(buf, ptr);
}

}  // namespace gonio::drivers::scpi

namespace gonio::drivers {

void ScpiClient::write(std::string_view command) {
  if (!command.empty() && command.back() == '\n') {
    link_->write_message(command);
    return;
  }
  buffer_.assign(command);
  buffer_ += '\n';
  link_->write_message(buffer_);
}

std::string ScpiClient::query(std::string_view command) {
  write(command);
  std::string answer = link_->read_message();
  while (!answer.empty() && (answer.back() == '\n' || answer.back() == '\r')) answer.pop_back();
  return answer;
}

double ScpiClient::query_number(std::string_view command) {
  return scpi::parse_number(query(command), device());
}

long long ScpiClient::query_integer(std::string_view command) {
  return scpi::parse_integer(query(command), device());
}

void ScpiClient::command(std::string_view command) {
  write(command);
  check_errors(command);
}

std::vector<scpi::ErrorEntry> ScpiClient::drain_errors() {
  std::vector<scpi::ErrorEntry> errors;
  // An instrument's queue holds a bounded number of entries; never loop on a broken one.
  for (int i = 0; i < 32; ++i) {
    auto e = scpi::parse_error(query("SYST:ERR?"), device());
    if (e.code == 0) return errors;
    errors.push_back(std::move(e));
  }
  throw DeviceError(DeviceError::Kind::Protocol,
                    device() + ": SYST:ERR? still reports errors after 32 reads");
}

void ScpiClient::check_errors(std::string_view after) {
  const auto errors = drain_errors();
  if (errors.empty()) return;
  std::string text = device() + ": SCPI error";
  if (!after.empty()) text += " after '" + std::string(scpi::trim(after)) + "'";
  text += ": ";
  for (std::size_t i = 0; i < errors.size(); ++i) {
    if (i) text += "; ";
    text += std::to_string(errors[i].code) + " \"" + errors[i].message + "\"";
  }
  throw DeviceError(DeviceError::Kind::Protocol, text);
}

}  // namespace gonio::drivers
