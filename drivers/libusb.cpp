// The libusb-1.0 backend: enumeration, opening by VID/PID/serial, interface claim with kernel
// driver auto-detach, synchronous transfers and the mapping of libusb errors to DeviceError.
#include "gonio/drivers/libusb.hpp"

#include <libusb.h>

#include <algorithm>
#include <climits>
#include <optional>

#include "gonio/drivers/usb_catalog.hpp"

namespace gonio::drivers {

std::string udev_hint() {
  return "permission denied: install udev/70-gonio.rules into /etc/udev/rules.d/, run "
         "'udevadm control --reload' and replug the device";
}

DeviceError::Kind libusb_error_kind(int code) {
  switch (code) {
    case LIBUSB_ERROR_NO_DEVICE:
      return DeviceError::Kind::Disconnected;
    case LIBUSB_ERROR_TIMEOUT:
      return DeviceError::Kind::Timeout;
    case LIBUSB_ERROR_BUSY:
      return DeviceError::Kind::Busy;
    case LIBUSB_ERROR_ACCESS:
      return DeviceError::Kind::AccessDenied;
    case LIBUSB_ERROR_NOT_FOUND:
      return DeviceError::Kind::NotFound;
    case LIBUSB_ERROR_PIPE:
    case LIBUSB_ERROR_OVERFLOW:
      return DeviceError::Kind::Protocol;
    default:
      return DeviceError::Kind::Other;
  }
}

DeviceError libusb_device_error(int code, const std::string& device, const std::string& action) {
  std::string reason;
  switch (code) {
    case LIBUSB_ERROR_NO_DEVICE:
      reason = "the device was disconnected";
      break;
    case LIBUSB_ERROR_TIMEOUT:
      reason = "timed out";
      break;
    case LIBUSB_ERROR_BUSY:
      reason = "the device is in use by another program or driver";
      break;
    case LIBUSB_ERROR_ACCESS:
      reason = udev_hint();
      break;
    case LIBUSB_ERROR_NOT_FOUND:
      reason = "not found";
      break;
    case LIBUSB_ERROR_PIPE:
      reason = "the device stalled the request";
      break;
    case LIBUSB_ERROR_OVERFLOW:
      reason = "the device sent more data than requested";
      break;
    default:
      reason = libusb_strerror(static_cast<libusb_error>(code));
  }
  return DeviceError(libusb_error_kind(code), action + " on USB device " + device + ": " + reason);
}

namespace {

unsigned int to_timeout_ms(std::chrono::milliseconds t) {
  // 0 means "wait forever" to libusb: never pass it.
  const auto ms = t.count();
  if (ms < 1) return 1;
  if (ms > INT_MAX) return INT_MAX;
  return static_cast<unsigned int>(ms);
}

std::string read_string(libusb_device_handle* handle, std::uint8_t index) {
  if (index == 0) return {};
  unsigned char buf[256];
  const int n = libusb_get_string_descriptor_ascii(handle, index, buf, sizeof buf);
  if (n <= 0) return {};
  return std::string(reinterpret_cast<const char*>(buf), static_cast<std::size_t>(n));
}

struct InterfaceChoice {
  int number = 0;
  std::uint8_t cls = 0, subclass = 0, protocol = 0;
  UsbEndpoints endpoints;
};

// The interface protocol code talks to, with its endpoints from the descriptors.
std::optional<InterfaceChoice> choose_interface(libusb_device* dev) {
  libusb_config_descriptor* config = nullptr;
  if (libusb_get_active_config_descriptor(dev, &config) != 0 &&
      libusb_get_config_descriptor(dev, 0, &config) != 0)
    return std::nullopt;
  const libusb_interface_descriptor* best = nullptr;
  int best_rank = -1;
  for (int i = 0; i < config->bNumInterfaces; ++i) {
    const libusb_interface& itf = config->interface[i];
    if (itf.num_altsetting < 1) continue;
    const libusb_interface_descriptor& alt = itf.altsetting[0];
    int rank = 0;
    if (alt.bInterfaceClass == 0xFE && alt.bInterfaceSubClass == 0x03)
      rank = 2;
    else if (alt.bInterfaceClass == 0xFF)
      rank = 1;
    if (rank > best_rank) {
      best_rank = rank;
      best = &alt;
    }
  }
  std::optional<InterfaceChoice> out;
  if (best) {
    InterfaceChoice c;
    c.number = best->bInterfaceNumber;
    c.cls = best->bInterfaceClass;
    c.subclass = best->bInterfaceSubClass;
    c.protocol = best->bInterfaceProtocol;
    c.endpoints = UsbEndpoints{0, 0, 0, 64};
    for (int e = 0; e < best->bNumEndpoints; ++e) {
      const libusb_endpoint_descriptor& ep = best->endpoint[e];
      const int type = ep.bmAttributes & LIBUSB_TRANSFER_TYPE_MASK;
      const bool in = (ep.bEndpointAddress & LIBUSB_ENDPOINT_IN) != 0;
      if (type == LIBUSB_TRANSFER_TYPE_BULK && in && c.endpoints.bulk_in == 0) {
        c.endpoints.bulk_in = ep.bEndpointAddress;
        c.endpoints.max_packet = static_cast<std::uint16_t>(ep.wMaxPacketSize & 0x7FF);
      } else if (type == LIBUSB_TRANSFER_TYPE_BULK && !in && c.endpoints.bulk_out == 0) {
        c.endpoints.bulk_out = ep.bEndpointAddress;
      } else if (type == LIBUSB_TRANSFER_TYPE_INTERRUPT && in && c.endpoints.interrupt_in == 0) {
        c.endpoints.interrupt_in = ep.bEndpointAddress;
      }
    }
    if (c.endpoints.max_packet == 0) c.endpoints.max_packet = 64;
    out = c;
  }
  libusb_free_config_descriptor(config);
  return out;
}

UsbIdentity basic_identity(libusb_device* dev, const libusb_device_descriptor& desc) {
  UsbIdentity id;
  id.vid = desc.idVendor;
  id.pid = desc.idProduct;
  id.bcd_device = desc.bcdDevice;
  if (auto choice = choose_interface(dev)) {
    id.interface_number = choice->number;
    id.interface_class = choice->cls;
    id.interface_subclass = choice->subclass;
    id.interface_protocol = choice->protocol;
  }
  return id;
}

void read_strings(libusb_device_handle* h, const libusb_device_descriptor& desc, UsbIdentity& id) {
  id.serial = read_string(h, desc.iSerialNumber);
  id.manufacturer = read_string(h, desc.iManufacturer);
  id.product = read_string(h, desc.iProduct);
}

class DeviceList {
 public:
  explicit DeviceList(libusb_context* ctx) {
    const ssize_t n = libusb_get_device_list(ctx, &devices_);
    if (n < 0) throw libusb_device_error(static_cast<int>(n), "bus", "listing devices");
    count_ = static_cast<std::size_t>(n);
  }
  ~DeviceList() { libusb_free_device_list(devices_, 1); }
  DeviceList(const DeviceList&) = delete;
  DeviceList& operator=(const DeviceList&) = delete;
  std::span<libusb_device*> devices() { return {devices_, count_}; }

 private:
  libusb_device** devices_ = nullptr;
  std::size_t count_ = 0;
};

class LibusbTransport final : public UsbTransport {
 public:
  LibusbTransport(std::shared_ptr<libusb_context> ctx, libusb_device_handle* handle,
                  UsbIdentity identity, UsbEndpoints endpoints)
      : context_(std::move(ctx)),
        handle_(handle),
        identity_(std::move(identity)),
        endpoints_(endpoints),
        name_(identity_.describe()) {}

  ~LibusbTransport() override {
    libusb_release_interface(handle_, identity_.interface_number);
    libusb_close(handle_);
  }

  const UsbIdentity& identity() const override { return identity_; }
  UsbEndpoints endpoints() const override { return endpoints_; }

  std::size_t control(std::uint8_t request_type, std::uint8_t request, std::uint16_t value,
                      std::uint16_t index, std::span<std::uint8_t> data,
                      std::chrono::milliseconds timeout) override {
    if (data.size() > 0xFFFF)
      throw DeviceError(DeviceError::Kind::Other, "control transfer too long for " + name_);
    const int r =
        libusb_control_transfer(handle_, request_type, request, value, index, data.data(),
                                static_cast<std::uint16_t>(data.size()), to_timeout_ms(timeout));
    if (r < 0) throw libusb_device_error(r, name_, "control request " + std::to_string(request));
    return static_cast<std::size_t>(r);
  }

  void bulk_write(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                  std::chrono::milliseconds timeout) override {
    if (data.size() > INT_MAX)
      throw DeviceError(DeviceError::Kind::Other, "bulk write too long for " + name_);
    // A device may take only part of a transfer before the timeout (libusb then reports
    // LIBUSB_ERROR_TIMEOUT with transferred > 0): the rest goes in further transfers, so the
    // message arrives whole and once. Each transfer makes progress or ends the write.
    std::size_t sent = 0;
    while (sent < data.size()) {
      int transferred = 0;
      // libusb takes a non-const buffer for both directions; an OUT transfer only reads it.
      auto* bytes = const_cast<unsigned char*>(data.data() + sent);
      const int r =
          libusb_bulk_transfer(handle_, endpoint, bytes, static_cast<int>(data.size() - sent),
                               &transferred, to_timeout_ms(timeout));
      sent += static_cast<std::size_t>(std::max(transferred, 0));
      if (r == 0 || (r == LIBUSB_ERROR_TIMEOUT && transferred > 0)) continue;
      if (sent == 0) throw libusb_device_error(r, name_, "bulk write");
      const DeviceError cause = libusb_device_error(r, name_, "bulk write");
      throw PartialWriteError(cause.kind(),
                              std::string(cause.what()) + " after " + std::to_string(sent) +
                                  " of " + std::to_string(data.size()) + " bytes were sent",
                              sent, data.size());
    }
  }

  std::size_t bulk_read(std::uint8_t endpoint, std::span<std::uint8_t> buffer,
                        std::chrono::milliseconds timeout) override {
    if (buffer.size() > INT_MAX) buffer = buffer.first(INT_MAX);
    int transferred = 0;
    const int r =
        libusb_bulk_transfer(handle_, endpoint, buffer.data(), static_cast<int>(buffer.size()),
                             &transferred, to_timeout_ms(timeout));
    if (r == LIBUSB_ERROR_TIMEOUT && transferred > 0) return static_cast<std::size_t>(transferred);
    if (r < 0) throw libusb_device_error(r, name_, "bulk read");
    return std::min(static_cast<std::size_t>(transferred), buffer.size());
  }

  void clear_halt(std::uint8_t endpoint) override {
    const int r = libusb_clear_halt(handle_, endpoint);
    if (r < 0) throw libusb_device_error(r, name_, "clear halt");
  }

 private:
  std::shared_ptr<libusb_context> context_;  // outlives the handle
  libusb_device_handle* handle_;
  UsbIdentity identity_;
  UsbEndpoints endpoints_;
  std::string name_;
};

}  // namespace

LibusbBus::LibusbBus() {
  libusb_context* ctx = nullptr;
  const int r = libusb_init(&ctx);
  if (r < 0)
    throw DeviceError(DeviceError::Kind::Other, std::string("cannot initialise libusb: ") +
                                                    libusb_strerror(static_cast<libusb_error>(r)));
  context_ = std::shared_ptr<libusb_context>(ctx, [](libusb_context* c) { libusb_exit(c); });
}

LibusbBus::~LibusbBus() = default;

std::optional<LibusbBus::Strings> LibusbBus::cached(int bus, int address) {
  std::lock_guard lock(cache_mutex_);
  auto it = strings_.find({bus, address});
  if (it == strings_.end()) return std::nullopt;
  return it->second;
}

void LibusbBus::remember(int bus, int address, const UsbIdentity& id) {
  std::lock_guard lock(cache_mutex_);
  strings_[{bus, address}] = Strings{id.serial, id.manufacturer, id.product};
}

std::vector<UsbIdentity> LibusbBus::list() {
  DeviceList devices(context_.get());
  std::vector<UsbIdentity> out;
  for (libusb_device* dev : devices.devices()) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(dev, &desc) != 0) continue;
    UsbIdentity id = basic_identity(dev, desc);
    const int bus = libusb_get_bus_number(dev), address = libusb_get_device_address(dev);
    if (auto s = cached(bus, address)) {
      id.serial = s->serial;
      id.manufacturer = s->manufacturer;
      id.product = s->product;
    } else if (find_supported_device(desc.idVendor, desc.idProduct)) {
      libusb_device_handle* h = nullptr;
      if (libusb_open(dev, &h) == 0) {
        read_strings(h, desc, id);
        libusb_close(h);
        remember(bus, address, id);
      }
    }
    out.push_back(std::move(id));
  }
  return out;
}

std::unique_ptr<UsbTransport> LibusbBus::open(std::uint16_t vid, std::uint16_t pid,
                                              const std::string& serial) {
  UsbIdentity wanted;
  wanted.vid = vid;
  wanted.pid = pid;
  wanted.serial = serial;
  std::optional<DeviceError> first_failure;  // a candidate we could not open (e.g. access)
  DeviceList devices(context_.get());
  for (libusb_device* dev : devices.devices()) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(dev, &desc) != 0) continue;
    if (desc.idVendor != vid || desc.idProduct != pid) continue;
    UsbIdentity id = basic_identity(dev, desc);
    const int bus = libusb_get_bus_number(dev), address = libusb_get_device_address(dev);
    const auto known = cached(bus, address);
    if (known && !serial.empty() && known->serial != serial) continue;
    libusb_device_handle* h = nullptr;
    int r = libusb_open(dev, &h);
    if (r != 0) {
      if (!first_failure) first_failure = libusb_device_error(r, wanted.describe(), "opening");
      continue;
    }
    read_strings(h, desc, id);
    remember(bus, address, id);
    if (!serial.empty() && id.serial != serial) {
      libusb_close(h);
      continue;
    }
    auto choice = choose_interface(dev);
    if (!choice) {
      libusb_close(h);
      throw DeviceError(DeviceError::Kind::Protocol,
                        "USB device " + id.describe() + " has no usable interface");
    }
    libusb_set_auto_detach_kernel_driver(h, 1);  // not supported everywhere: fine to ignore
    r = libusb_claim_interface(h, choice->number);
    if (r != 0) {
      libusb_close(h);
      throw libusb_device_error(r, id.describe(),
                                "claiming interface " + std::to_string(choice->number));
    }
    return std::make_unique<LibusbTransport>(context_, h, std::move(id), choice->endpoints);
  }
  if (first_failure) throw *first_failure;
  throw DeviceError(DeviceError::Kind::NotFound,
                    "USB device " + wanted.describe() + " not found (is it plugged in?)");
}

}  // namespace gonio::drivers
