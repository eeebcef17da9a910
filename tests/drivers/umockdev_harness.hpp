// Hosts simulated USB devices (any gonio::UsbDeviceModel) under umockdev, so tests drive them
// through the real libusb backend (gonio::LibusbBus) exactly as real hardware would be driven.
//
//   class MyTest : public gonio::test::UmockdevFixture {};
//   TEST_F(MyTest, Reads) {
//     auto model = std::make_shared<MyModel>();
//     bed().add_device(model);               // /dev/bus/usb/001/00N with generated descriptors
//     gonio::LibusbBus bus;                  // create the bus after adding the devices
//     auto t = bus.open(vid, pid, serial);
//   }
//
// The descriptors (device, configuration, one interface, its endpoints, string descriptors for
// manufacturer / product / serial) come from the model's identity() and endpoints(). An ioctl
// handler answers usbdevfs (capabilities, claim / release, GETDRIVER -> ENODATA, SUBMITURB for
// control and bulk, REAPURB[NDELAY], DISCARDURB, CLEAR_HALT, ...) by calling the model under one
// lock; it runs on umockdev's own thread. A bulk IN the model answers with std::nullopt stays
// pending until the model has data or libusb cancels it at its timeout (DISCARDURB); so does a
// bulk OUT the model takes only in part (bulk_out_accepted), which then reports the bytes that
// went, as a device that NAKs the rest of a transfer makes the kernel report. A model
// that throws DeviceError(Disconnected) makes its device node answer ENODEV from then on; call
// replug() to make it reappear (at a new device number, as a re-enumeration does).
// The test binary must be linked with libumockdev-preload (tests/drivers/CMakeLists.txt does it
// for every test_umockdev_*.cpp). The emulated fd always polls ready, so libusb busy-polls while
// it waits: keep timeouts in these tests short.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <memory>
#include <string>

#include "gonio/drivers/usb.hpp"

namespace gonio::test {

class UmockdevBed {
 public:
  UmockdevBed();
  ~UmockdevBed();
  UmockdevBed(const UmockdevBed&) = delete;
  UmockdevBed& operator=(const UmockdevBed&) = delete;

  // Adds the device; returns its device number N (/dev/bus/usb/001/00N).
  int add_device(std::shared_ptr<drivers::UsbDeviceModel> model);
  // Removes the device with this serial (its node answers ENODEV); replug() adds it again.
  void unplug(const std::string& serial);
  void replug(const std::string& serial);

  // URBs libusb cancelled (DISCARDURB), e.g. after a bulk read timed out.
  std::size_t discarded_urbs() const;
  // URBs submitted to the device with this serial, all nodes it had.
  std::size_t submitted_urbs(const std::string& serial) const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// A gtest fixture with a fresh testbed per test (never a global one: see the harness notes).
class UmockdevFixture : public ::testing::Test {
 protected:
  void SetUp() override { bed_ = std::make_unique<UmockdevBed>(); }
  void TearDown() override { bed_.reset(); }
  UmockdevBed& bed() { return *bed_; }

 private:
  std::unique_ptr<UmockdevBed> bed_;
};

}  // namespace gonio::test
