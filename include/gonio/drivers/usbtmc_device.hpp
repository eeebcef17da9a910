// One USBTMC instrument driven over a UsbTransport (UsbtmcDevice), and the message link SCPI
// runs over (MessageLink): messages split into DEV_DEP_MSG_OUT transfers, replies assembled across
// transfers until EOM with the codec of usbtmc.hpp, and the abort / clear recovery after a
// timeout.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/drivers/usb.hpp"
#include "gonio/drivers/usbtmc.hpp"
namespace gonio::drivers {

// A message-based instrument link (what SCPI runs over): whole messages out, whole messages in.
class MessageLink {
 public:
  virtual ~MessageLink() = default;
  virtual void write_message(std::string_view message) = 0;
  virtual std::string read_message() = 0;
  // Brings the link back to a clean state (device clear).
  virtual void clear() = 0;
  // The instrument, for error messages.
  virtual const std::string& name() const = 0;
};

struct UsbtmcOptions {
  std::chrono::milliseconds timeout{2000};
  // TransferSize asked for in each REQUEST_DEV_DEP_MSG_IN.
  std::uint32_t read_chunk = 4096;
  // Largest payload per DEV_DEP_MSG_OUT transfer; longer messages are split.
  std::size_t write_chunk = 4096;
  // Upper bound of one reply message across all its transfers.
  std::size_t max_reply = 1 << 20;
  // Polls of a pending CHECK_*_STATUS before giving up.
  int max_status_polls = 50;
  std::chrono::milliseconds status_poll_interval{1};
  std::optional<std::uint8_t> term_char;
};

// One USBTMC instrument over a UsbTransport. Endpoints come from the transport.
class UsbtmcDevice final : public MessageLink {
 public:
  UsbtmcDevice(std::unique_ptr<UsbTransport> transport, UsbtmcOptions options = {},
               std::string name = {});

  void write_message(std::string_view message) override;
  std::string read_message() override;
  // INITIATE_CLEAR, CHECK_CLEAR_STATUS until done, then clear halt on bulk OUT.
  void clear() override;
  const std::string& name() const override { return name_; }

  void write(std::span<const std::uint8_t> message);
  std::vector<std::uint8_t> read();
  usbtmc::Capabilities capabilities();

  // Abort the bulk transfer with this bTag (the recovery after a timeout). Return false when the
  // device reports no transfer in progress.
  bool abort_bulk_in(std::uint8_t tag);
  bool abort_bulk_out(std::uint8_t tag);

  // The open transport; throws DeviceError(Disconnected) after close_transport().
  UsbTransport& transport() { return tx(); }
  // Releases the transport (before reopening the device); later transfers throw Disconnected.
  void close_transport();
  // Swaps in a freshly opened transport (after a reconnect); the tag sequence continues.
  void replace_transport(std::unique_ptr<UsbTransport> transport);
  std::uint8_t next_tag() const { return tags_.peek(); }
  const UsbtmcOptions& options() const { return options_; }

 private:
  void read_transfer(std::uint8_t tag, std::uint32_t requested);
  std::size_t control_in(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                         std::uint16_t index, std::span<std::uint8_t> data);
  [[noreturn]] void fail(const std::string& what) const;
  UsbTransport& tx();

  std::unique_ptr<UsbTransport> transport_;
  UsbtmcOptions options_;
  std::string name_;
  UsbEndpoints endpoints_;
  usbtmc::TagCounter tags_;
  std::vector<std::uint8_t> out_buffer_;
  std::vector<std::uint8_t> in_buffer_;
  usbtmc::ReplyAssembler assembler_;
};

}  // namespace gonio::drivers
