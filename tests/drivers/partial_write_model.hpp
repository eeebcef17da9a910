// A simulated APT controller whose bulk OUT endpoint takes only the first bytes of one chosen
// frame's transfer and then NAKs (the host's write times out with part of the frame sent), and
// that records every byte it receives, so tests can check that the controller's stream holds
// only whole, valid frames. Hosted on the in-process bus or under umockdev.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "gonio/drivers/apt.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/sim/apt_controller.hpp"

namespace gonio::test {

class PartialWriteController final : public drivers::UsbDeviceModel {
 public:
  // The first transfer that starts with a frame of `message_id` is taken up to `head` bytes;
  // then `refusals` further transfers are refused whole (nothing taken) before the device takes
  // data again.
  PartialWriteController(std::shared_ptr<sim::SimAptController> inner, std::uint16_t message_id,
                         std::size_t head, int refusals = 0)
      : inner_(std::move(inner)), message_id_(message_id), head_(head), refusals_(refusals) {}

  drivers::UsbIdentity identity() const override { return inner_->identity(); }
  drivers::UsbEndpoints endpoints() const override { return inner_->endpoints(); }
  std::optional<std::size_t> control(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                                     std::uint16_t index, std::span<std::uint8_t> data) override {
    return inner_->control(type, request, value, index, data);
  }
  std::size_t bulk_out_accepted(std::uint8_t, std::span<const std::uint8_t> data) override {
    std::lock_guard lock(mutex_);
    if (!cut_ && data.size() > head_ && data.size() >= 2 &&
        (data[0] | data[1] << 8) == message_id_) {
      cut_ = true;
      return head_;
    }
    if (cut_ && refusals_ > 0) {
      --refusals_;
      return 0;
    }
    return data.size();
  }
  void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) override {
    {
      std::lock_guard lock(mutex_);
      stream_.insert(stream_.end(), data.begin(), data.end());
    }
    inner_->bulk_out(endpoint, data);
  }
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                   std::size_t max_length) override {
    return inner_->bulk_in(endpoint, max_length);
  }
  std::optional<drivers::Clock::Duration> next_data_time() override {
    return inner_->next_data_time();
  }

  bool cut() const {
    std::lock_guard lock(mutex_);
    return cut_;
  }
  // The IDs of the frames the controller received, in order. Fails the test (and stops at) a
  // malformed frame, an unknown ID or bytes left over after the last frame.
  std::vector<std::uint16_t> received_frames() const {
    std::lock_guard lock(mutex_);
    drivers::apt::FrameSplitter splitter;
    splitter.feed(stream_);
    std::vector<std::uint16_t> ids;
    drivers::apt::Frame frame;
    std::string error;
    for (;;) {
      const auto r = splitter.next(frame, error);
      if (r == drivers::apt::FrameSplitter::Result::NeedMore) break;
      EXPECT_EQ(r, drivers::apt::FrameSplitter::Result::Frame) << "malformed frame: " << error;
      if (r != drivers::apt::FrameSplitter::Result::Frame) break;
      ids.push_back(frame.id);
    }
    EXPECT_EQ(splitter.unknown_skipped(), 0u) << "bytes that are no known frame";
    EXPECT_EQ(splitter.buffered(), 0u) << "a frame cut short";
    return ids;
  }

 private:
  std::shared_ptr<sim::SimAptController> inner_;
  std::uint16_t message_id_;
  std::size_t head_;
  int refusals_;
  mutable std::mutex mutex_;
  bool cut_ = false;
  std::vector<std::uint8_t> stream_;
};

// How many frames of `id` the list holds.
inline std::size_t count_frames(const std::vector<std::uint16_t>& ids, std::uint16_t id) {
  std::size_t n = 0;
  for (const auto i : ids) n += i == id ? 1 : 0;
  return n;
}

}  // namespace gonio::test
