// The simulated PM100-class meter: USBTMC device side (bulk headers, reply framing, class
// requests), a SCPI command interpreter with long/short mnemonics, numeric channel suffixes and an
// error queue, and the detector physics on top of the optical bench.
#include "gonio/drivers/pm100_sim.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "gonio/core/random.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/drivers/scpi.hpp"

namespace gonio {

using namespace usbtmc;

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
  return scpi::trim(s);
}

constexpr std::uint64_t kNoiseStream = stream_id("pm100sim.noise");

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

UsbIdentity Pm100SimConfig::default_identity() {
  UsbIdentity id;
  id.vid = pm100::kVendorId;
  id.pid = pm100::kPidPm100Usb;
  id.bcd_device = 0x0100;
  id.serial = "P0000001";
  id.manufacturer = "Thorlabs";
  id.product = "PM100USB";
  id.interface_class = 0xFE;
  id.interface_subclass = 0x03;
  id.interface_protocol = 0x01;
  id.interface_number = 0;
  return id;
}

SimulatedPm100::SimulatedPm100(Pm100SimConfig config, std::shared_ptr<OpticalBench> bench,
                               std::shared_ptr<Clock> clock)
    : config_(std::move(config)), bench_(std::move(bench)), clock_(std::move(clock)) {
  if (!bench_) throw Error("simulated power meter: no optical bench");
  if (!clock_) throw Error("simulated power meter: no clock");
  if (config_.channels < 1 || config_.channels > 8)
    throw Error("simulated power meter: 1 to 8 channels");
  if (config_.ranges_w.empty() || !std::is_sorted(config_.ranges_w.begin(), config_.ranges_w.end()))
    throw Error("simulated power meter: ranges must be given in ascending order");
  name_ = device_label(config_.identity, "simulated power meter");
  reset_state();
}

void SimulatedPm100::reset_state() {
  ChannelState initial;
  initial.wavelength_nm = config_.wavelength_nm;
  initial.range_index = config_.ranges_w.size() - 1;
  channels_.assign(static_cast<std::size_t>(config_.channels), initial);
  errors_.clear();
  input_.clear();
  input_overflow_ = false;
  output_.clear();
  pending_.reset();
  in_transfer_.clear();
  in_offset_ = 0;
}

UsbIdentity SimulatedPm100::identity() const {
  return config_.identity;
}
UsbEndpoints SimulatedPm100::endpoints() const {
  return config_.endpoints;
}

void SimulatedPm100::reconnect() {
  std::lock_guard lock(mutex_);
  disconnected_ = false;
  reset_state();
}

bool SimulatedPm100::disconnected() const {
  std::lock_guard lock(mutex_);
  return disconnected_;
}

void SimulatedPm100::set_faults(Pm100SimFaults faults) {
  std::lock_guard lock(mutex_);
  config_.faults = std::move(faults);
}

Pm100SimStats SimulatedPm100::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

double SimulatedPm100::wavelength(int channel) const {
  std::lock_guard lock(mutex_);
  return channels_.at(static_cast<std::size_t>(channel)).wavelength_nm;
}
int SimulatedPm100::averaging(int channel) const {
  std::lock_guard lock(mutex_);
  return channels_.at(static_cast<std::size_t>(channel)).averaging;
}
bool SimulatedPm100::auto_range(int channel) const {
  std::lock_guard lock(mutex_);
  return channels_.at(static_cast<std::size_t>(channel)).auto_range;
}
double SimulatedPm100::range(int channel) const {
  std::lock_guard lock(mutex_);
  const auto c = static_cast<std::size_t>(channel);
  return current_range(channels_.at(c), true_detector_power(channels_[c], c));
}
double SimulatedPm100::zero_offset(int channel) const {
  std::lock_guard lock(mutex_);
  return channels_.at(static_cast<std::size_t>(channel)).zero_offset_w;
}
double SimulatedPm100::expected_reading(int channel) const {
  std::lock_guard lock(mutex_);
  const auto c = static_cast<std::size_t>(channel);
  const auto& ch = channels_.at(c);
  return true_detector_power(ch, c) - ch.zero_offset_w;
}

void SimulatedPm100::count_transfer() {
  if (disconnected_) throw DeviceError(DeviceError::Kind::Disconnected, name_ + " is disconnected");
  ++stats_.transfers;
  if (config_.faults.disconnect_at_transfer != 0 &&
      stats_.transfers == config_.faults.disconnect_at_transfer) {
    disconnected_ = true;
    throw DeviceError(DeviceError::Kind::Disconnected, name_ + " was disconnected");
  }
}

// ---- USBTMC device side -------------------------------------------------------------------

void SimulatedPm100::bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (endpoint != config_.endpoints.bulk_out)
    throw DeviceError(DeviceError::Kind::Protocol,
                      name_ + ": no bulk OUT endpoint " + std::to_string(endpoint));
  BulkOutHeader h;
  try {
    h = decode_bulk_out_header(data, name_);
  } catch (const DeviceError&) {
    // A real meter stalls the endpoint; the host sees the transfer fail.
    ++stats_.malformed;
    throw;
  }
  switch (h.msg_id) {
    case kDevDepMsgOut: {
      last_out_tag_ = h.tag;
      const auto payload = dev_dep_msg_out_payload(data, h);
      if (input_.size() + payload.size() > config_.max_input) {
        input_overflow_ = true;
      } else {
        input_.append(reinterpret_cast<const char*>(payload.data()), payload.size());
      }
      if (h.eom()) {
        if (input_overflow_) {
          push_error(kInputOverrun, "Input buffer overrun");
        } else {
          execute_message(input_);
        }
        input_.clear();
        input_overflow_ = false;
      }
      break;
    }
    case kRequestDevDepMsgIn: {
      ++stats_.requests_in;
      PendingRequest req;
      req.tag = h.tag;
      req.max_size = h.transfer_size;
      for (const auto& [k, fault] : config_.faults.replies)
        if (k == stats_.requests_in) req.fault = fault;
      pending_ = req;
      in_transfer_.clear();
      in_offset_ = 0;
      last_in_tag_ = h.tag;
      break;
    }
    default:  // TRIGGER: a measurement on every channel, like INIT
      for (std::size_t c = 0; c < channels_.size(); ++c) channels_[c].fetched = measure(c);
      break;
  }
}

std::optional<std::vector<std::uint8_t>> SimulatedPm100::bulk_in(std::uint8_t endpoint,
                                                                 std::size_t max_length) {
  std::lock_guard lock(mutex_);
  if (disconnected_) throw DeviceError(DeviceError::Kind::Disconnected, name_ + " is disconnected");
  if (endpoint != config_.endpoints.bulk_in)
    throw DeviceError(DeviceError::Kind::Protocol,
                      name_ + ": no bulk IN endpoint " + std::to_string(endpoint));
  if (in_offset_ >= in_transfer_.size()) {
    in_transfer_.clear();
    in_offset_ = 0;
    if (!pending_ || output_.empty()) return std::nullopt;
    if (pending_->fault == ReplyFault::NoReply) return std::nullopt;  // hung until aborted
    const PendingRequest req = *pending_;
    std::size_t n = std::min<std::size_t>(req.max_size, output_.size());
    if (config_.max_reply_data > 0) n = std::min(n, config_.max_reply_data);
    const bool eom = n == output_.size();
    std::string data = output_.substr(0, n);
    output_.erase(0, n);
    if (req.fault == ReplyFault::Garbage) data = std::string("#garbage") + (eom ? "\n" : "");
    encode_dev_dep_msg_in(
        req.tag, std::span(reinterpret_cast<const std::uint8_t*>(data.data()), data.size()), eom,
        in_transfer_);
    if (req.fault) {
      switch (*req.fault) {
        case ReplyFault::WrongTag: {
          const std::uint8_t other = req.tag == 255 ? 1 : static_cast<std::uint8_t>(req.tag + 1);
          in_transfer_[1] = other;
          in_transfer_[2] = static_cast<std::uint8_t>(~other);
          break;
        }
        case ReplyFault::WrongMsgId:
          in_transfer_[0] = kDevDepMsgOut;
          break;
        case ReplyFault::OversizeTransfer: {
          const std::uint32_t size = req.max_size + 64;
          for (int b = 0; b < 4; ++b)
            in_transfer_[4 + b] = static_cast<std::uint8_t>(size >> (8 * b));
          break;
        }
        case ReplyFault::Truncated: {
          // Announce the full length but cut the data short.
          const std::size_t keep = kHeaderSize + data.size() / 2;
          in_transfer_.resize(std::max<std::size_t>(keep, kHeaderSize + 1) - 1);
          break;
        }
        default:
          break;
      }
    }
    pending_.reset();
  }
  const std::size_t chunk = std::min(max_length, in_transfer_.size() - in_offset_);
  std::vector<std::uint8_t> out(
      in_transfer_.begin() + static_cast<std::ptrdiff_t>(in_offset_),
      in_transfer_.begin() + static_cast<std::ptrdiff_t>(in_offset_ + chunk));
  in_offset_ += chunk;
  count_transfer();
  return out;
}

std::optional<std::size_t> SimulatedPm100::control(std::uint8_t request_type, std::uint8_t request,
                                                   std::uint16_t value, std::uint16_t index,
                                                   std::span<std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (request_type != kRequestTypeInterface && request_type != kRequestTypeEndpoint)
    return std::nullopt;
  const bool to_endpoint = request_type == kRequestTypeEndpoint;
  auto reply = [&](std::initializer_list<std::uint8_t> bytes) -> std::optional<std::size_t> {
    if (data.size() < bytes.size()) return std::nullopt;
    std::copy(bytes.begin(), bytes.end(), data.begin());
    return bytes.size();
  };
  switch (request) {
    case kInitiateAbortBulkOut: {
      if (!to_endpoint || index != config_.endpoints.bulk_out) return std::nullopt;
      ++stats_.aborts_out;
      const auto tag = static_cast<std::uint8_t>(value);
      if (tag != last_out_tag_) return reply({kStatusTransferNotInProgress, last_out_tag_});
      input_.clear();
      input_overflow_ = false;
      return reply({kStatusSuccess, tag});
    }
    case kCheckAbortBulkOutStatus:
      if (!to_endpoint || index != config_.endpoints.bulk_out) return std::nullopt;
      return reply({kStatusSuccess, 0, 0, 0, 0, 0, 0, 0});
    case kInitiateAbortBulkIn: {
      if (!to_endpoint || index != config_.endpoints.bulk_in) return std::nullopt;
      ++stats_.aborts_in;
      const auto tag = static_cast<std::uint8_t>(value);
      const bool in_progress = pending_ || in_offset_ < in_transfer_.size();
      if (!in_progress) return reply({kStatusFailed, tag});
      if (tag != last_in_tag_) return reply({kStatusTransferNotInProgress, last_in_tag_});
      pending_.reset();
      in_transfer_.clear();
      in_offset_ = 0;
      output_.clear();
      return reply({kStatusSuccess, tag});
    }
    case kCheckAbortBulkInStatus:
      if (!to_endpoint || index != config_.endpoints.bulk_in) return std::nullopt;
      return reply({kStatusSuccess, 0, 0, 0, 0, 0, 0, 0});
    case kInitiateClear:
      if (to_endpoint) return std::nullopt;
      ++stats_.clears;
      input_.clear();
      input_overflow_ = false;
      output_.clear();
      pending_.reset();
      in_transfer_.clear();
      in_offset_ = 0;
      return reply({kStatusSuccess});
    case kCheckClearStatus:
      if (to_endpoint) return std::nullopt;
      return reply({kStatusSuccess, 0});
    case kGetCapabilities: {
      if (to_endpoint || data.size() < kCapabilitiesLength) return std::nullopt;
      ++stats_.capabilities;
      Capabilities caps;
      caps.bcd_usbtmc = 0x0100;
      caps.indicator_pulse = true;
      caps.term_char = false;
      caps.bcd_usb488 = 0x0100;
      caps.usb488_interface = true;
      caps.usb488_ren_control = true;
      caps.usb488_trigger = true;
      caps.scpi = true;
      caps.sr1 = caps.rl1 = caps.dt1 = true;
      const auto bytes = encode_capabilities(caps);
      std::copy(bytes.begin(), bytes.end(), data.begin());
      return bytes.size();
    }
    case kIndicatorPulse:
      return reply({kStatusSuccess});
    case kReadStatusByte: {
      // Bit 4 (MAV) when output is queued, bit 2 when the error queue is not empty.
      const auto stb =
          static_cast<std::uint8_t>((output_.empty() ? 0 : 0x10) | (errors_.empty() ? 0 : 0x04));
      return reply({kStatusSuccess, static_cast<std::uint8_t>(value), stb});
    }
    case kRenControl:
    case kGoToLocal:
    case kLocalLockout:
      return reply({kStatusSuccess});
    default:
      return std::nullopt;
  }
}

// ---- SCPI -----------------------------------------------------------------------------------

void SimulatedPm100::push_error(int code, std::string_view text) {
  if (errors_.size() >= config_.error_queue_size) {
    errors_.back() = {kQueueOverflow, "Queue overflow"};
    return;
  }
  errors_.emplace_back(code, std::string(text));
}

void SimulatedPm100::answer(std::string text) {
  if (!output_.empty()) output_ += ';';
  output_ += text;
}

void SimulatedPm100::answer_number(double value) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9E", value);
  answer(buf);
}

void SimulatedPm100::execute_message(std::string_view message) {
  ++stats_.messages;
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

void SimulatedPm100::execute(std::string_view command) {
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
      const auto errors = errors_;
      reset_state();
      errors_ = errors;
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
  ChannelState& ch = channels_[c];

  auto number_argument = [&]() -> std::optional<double> {
    if (argument.empty()) {
      push_error(kMissingParameter, "Missing parameter");
      return std::nullopt;
    }
    const auto v = scpi::try_parse_number(argument);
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
      answer_number(measure(c));
      break;
    case Op::MeasCurr: {
      const double p = measure(c);
      answer_number(std::fabs(p) >= pm100::kOverRange ? p : p * config_.responsivity_a_per_w);
      break;
    }
    case Op::ConfPow:
      break;
    case Op::Init:
      ch.fetched = measure(c);
      break;
    case Op::Fetch:
      if (!ch.fetched) {
        push_error(kDataStale, "Data corrupt or stale");
        break;
      }
      answer_number(*ch.fetched);
      break;
    case Op::Read:
      ch.fetched = measure(c);
      answer_number(*ch.fetched);
      break;
    case Op::Range:
      if (query) {
        answer_number(current_range(ch, true_detector_power(ch, c)));
      } else if (const auto v = number_argument()) {
        const auto index = range_index_for(*v);
        if (!index) {
          push_error(kDataOutOfRange, "Data out of range");
        } else {
          ch.range_index = *index;
          ch.auto_range = false;
        }
      }
      break;
    case Op::RangeAuto:
      if (query) {
        answer(ch.auto_range ? "1" : "0");
      } else {
        const std::string a = upper(argument);
        if (a == "ON" || a == "1") {
          ch.auto_range = true;
        } else if (a == "OFF" || a == "0") {
          // Keep the range auto range had picked for the current signal.
          ch.range_index = auto_range_index(true_detector_power(ch, c));
          ch.auto_range = false;
        } else {
          push_error(argument.empty() ? kMissingParameter : kIllegalParameter,
                     argument.empty() ? "Missing parameter" : "Illegal parameter value");
        }
      }
      break;
    case Op::Wavelength:
      if (query) {
        answer_number(ch.wavelength_nm);
      } else if (const auto v = number_argument()) {
        if (*v < config_.min_wavelength_nm || *v > config_.max_wavelength_nm)
          push_error(kDataOutOfRange, "Data out of range");
        else
          ch.wavelength_nm = *v;
      }
      break;
    case Op::Averaging:
      if (query) {
        answer(std::to_string(ch.averaging));
      } else if (const auto v = number_argument()) {
        if (*v < 1 || *v > 1e6 || *v != std::floor(*v))
          push_error(kDataOutOfRange, "Data out of range");
        else
          ch.averaging = static_cast<int>(*v);
      }
      break;
    case Op::ZeroInit:
      // The zero adjustment stores what the detector sees now (shutter closed: dark + ambient).
      ch.zero_offset_w = true_detector_power(ch, c);
      ch.zeroing_until = clock_->now() + config_.zero_duration;
      break;
    case Op::ZeroState: {
      const bool running = clock_->now() < ch.zeroing_until;
      answer(std::to_string(running ? 1 - config_.zero_idle_value : config_.zero_idle_value));
      break;
    }
    case Op::ZeroMagnitude:
      answer_number(ch.zero_offset_w);
      break;
    default:
      push_error(kUndefinedHeader, "Undefined header");
      break;
  }
}

// ---- detector physics -----------------------------------------------------------------------

double SimulatedPm100::seconds_now() const {
  return std::chrono::duration<double>(clock_->now()).count();
}

double SimulatedPm100::true_detector_power(const ChannelState& ch, std::size_t channel) const {
  const std::size_t bench_channel = bench_->channel_for_wavelength(ch.wavelength_nm, channel);
  return bench_->detector_power(bench_channel) + config_.dark_offset_w +
         config_.dark_drift_w_per_s * seconds_now();
}

std::size_t SimulatedPm100::auto_range_index(double watts) const {
  for (std::size_t i = 0; i < config_.ranges_w.size(); ++i)
    if (std::fabs(watts) <= config_.ranges_w[i]) return i;
  return config_.ranges_w.size() - 1;
}

double SimulatedPm100::current_range(const ChannelState& ch, double watts) const {
  return config_.ranges_w[ch.auto_range ? auto_range_index(watts) : ch.range_index];
}

std::optional<std::size_t> SimulatedPm100::range_index_for(double watts) const {
  if (!(watts > 0)) return std::nullopt;
  for (std::size_t i = 0; i < config_.ranges_w.size(); ++i)
    if (watts <= config_.ranges_w[i] * (1 + 1e-9)) return i;
  return std::nullopt;
}

double SimulatedPm100::measure(std::size_t channel) {
  ChannelState& ch = channels_[channel];
  if (config_.sample_time.count() > 0) clock_->sleep_for(config_.sample_time * ch.averaging);
  const double truth = true_detector_power(ch, channel);
  const double range = current_range(ch, truth);
  if (config_.faults.saturate || truth > range * config_.over_range_factor) return 9.9e37;

  // Noise index: the geometry and how many readings this channel took at it.
  const std::uint64_t key = bench_->geometry_key();
  if (!ch.has_key || ch.last_key != key) {
    ch.last_key = key;
    ch.repeat = 0;
    ch.has_key = true;
  }
  const std::uint64_t index = splitmix64(key ^ splitmix64(ch.repeat++));
  const double variance =
      config_.shot_noise_w * std::max(truth, 0.0) + std::pow(config_.read_noise_rel * range, 2);
  double noise = 0;
  if (variance > 0) {
    const CounterRng rng(config_.seed, kNoiseStream);
    noise = rng.normal(index, channel) * std::sqrt(variance / ch.averaging);
  }
  return truth + noise - ch.zero_offset_w;
}

}  // namespace gonio
