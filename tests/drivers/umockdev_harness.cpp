// The umockdev harness: generated usbdevfs descriptors and an ioctl handler that answers the
// requests libusb makes by calling a simulated device model (see umockdev_harness.hpp).
#include "umockdev_harness.hpp"

#include <errno.h>
#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <umockdev.h>

#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <vector>

using namespace gonio::drivers;

namespace gonio::test {

namespace {

struct Urb {
  UMockdevIoctlData* urb = nullptr;     // the client's struct usbdevfs_urb (owned reference)
  UMockdevIoctlData* buffer = nullptr;  // its data buffer (owned reference)
  int status = 0;
  std::size_t offset = 0;           // where the reply goes (8 for control: after the setup)
  std::vector<std::uint8_t> reply;  // IN data to copy at reap time
  std::size_t actual_length = 0;
  // An OUT transfer the model took only in part: it stays pending (the device NAKs the rest)
  // until libusb discards it at its timeout, and then reports the bytes that went.
  bool out_stalled = false;
};

void release(Urb& u) {
  if (u.buffer) umockdev_ioctl_data_unref(u.buffer);
  if (u.urb) umockdev_ioctl_data_unref(u.urb);
  u.buffer = u.urb = nullptr;
}

void put_u16(std::vector<std::uint8_t>& v, std::uint16_t x) {
  v.push_back(static_cast<std::uint8_t>(x & 0xFF));
  v.push_back(static_cast<std::uint8_t>(x >> 8));
}

std::vector<std::uint8_t> device_descriptor(const UsbIdentity& id) {
  std::vector<std::uint8_t> d{18, 1};
  put_u16(d, 0x0200);
  d.insert(d.end(), {0, 0, 0, 64});
  put_u16(d, id.vid);
  put_u16(d, id.pid);
  put_u16(d, id.bcd_device);
  d.insert(d.end(), {1, 2, 3, 1});
  return d;
}

std::vector<std::uint8_t> config_descriptor(const UsbIdentity& id, const UsbEndpoints& ep) {
  struct Ep {
    std::uint8_t address, attributes, interval;
  };
  std::vector<Ep> eps;
  if (ep.bulk_out) eps.push_back({ep.bulk_out, 2, 0});
  if (ep.bulk_in) eps.push_back({ep.bulk_in, 2, 0});
  if (ep.interrupt_in) eps.push_back({ep.interrupt_in, 3, 1});
  const auto total = static_cast<std::uint16_t>(9 + 9 + 7 * eps.size());
  std::vector<std::uint8_t> d{9, 2};
  put_u16(d, total);
  d.insert(d.end(), {1, 1, 0, 0x80, 50});
  d.insert(d.end(), {9, 4, static_cast<std::uint8_t>(id.interface_number), 0,
                     static_cast<std::uint8_t>(eps.size()), id.interface_class,
                     id.interface_subclass, id.interface_protocol, 0});
  for (const auto& e : eps) {
    d.insert(d.end(), {7, 5, e.address, e.attributes});
    put_u16(d, e.attributes == 3 ? 8 : ep.max_packet);
    d.push_back(e.interval);
  }
  return d;
}

std::vector<std::uint8_t> string_descriptor(const std::string& s) {
  const std::size_t n = std::min<std::size_t>(s.size(), 126);
  std::vector<std::uint8_t> d{static_cast<std::uint8_t>(2 + 2 * n), 3};
  for (std::size_t i = 0; i < n; ++i) put_u16(d, static_cast<unsigned char>(s[i]));
  return d;
}

std::string hex(const std::vector<std::uint8_t>& bytes) {
  std::string out;
  char buf[3];
  for (auto b : bytes) {
    std::snprintf(buf, sizeof buf, "%02x", b);
    out += buf;
  }
  return out;
}

// Text for attribute lines: no newlines or backslashes.
std::string attr_text(const std::string& s) {
  std::string out;
  for (char c : s)
    if (c != '\n' && c != '\\') out += c;
  return out;
}

}  // namespace

struct Node {
  UmockdevBed::Impl* bed = nullptr;
  std::shared_ptr<UsbDeviceModel> model;
  UsbIdentity identity;
  UsbEndpoints endpoints;
  int devnum = 0;
  std::string dev_path, sys_path;
  bool alive = true;
  std::size_t submitted = 0;
  std::set<unsigned int> claimed;  // interfaces claimed (by any open handle), as the kernel tracks
  std::deque<Urb> pending, completed, discarded;
};

struct UmockdevBed::Impl {
  UMockdevTestbed* testbed = nullptr;
  UMockdevIoctlBase* handler = nullptr;  // one handler for every node, dispatching by devnode
  mutable std::mutex mutex;
  std::vector<std::unique_ptr<Node>> nodes;
  int next_devnum = 1;
  std::size_t discarded_total = 0;

  Node& plug(std::shared_ptr<UsbDeviceModel> model);
  static gboolean on_ioctl(UMockdevIoctlBase* handler, UMockdevIoctlClient* client, gpointer data);
};

namespace {

void kill_node(Node& n) {
  n.alive = false;
  while (!n.pending.empty()) {
    n.pending.front().status = -ESHUTDOWN;
    n.completed.push_back(n.pending.front());
    n.pending.pop_front();
  }
}

// Answers a standard request the harness handles itself (descriptors, configuration).
std::optional<std::size_t> standard_request(const Node& n, std::uint8_t type, std::uint8_t request,
                                            std::uint16_t value, std::span<std::uint8_t> data,
                                            std::vector<std::uint8_t>& reply) {
  if (request == 6 && (type & 0x80)) {  // GET_DESCRIPTOR
    const int kind = value >> 8, index = value & 0xFF;
    std::vector<std::uint8_t> d;
    if (kind == 1) {
      d = device_descriptor(n.identity);
    } else if (kind == 2) {
      d = config_descriptor(n.identity, n.endpoints);
    } else if (kind == 3) {
      if (index == 0)
        d = {4, 3, 0x09, 0x04};
      else if (index == 1)
        d = string_descriptor(n.identity.manufacturer);
      else if (index == 2)
        d = string_descriptor(n.identity.product);
      else if (index == 3)
        d = string_descriptor(n.identity.serial);
      else
        return std::nullopt;
    } else {
      return std::nullopt;
    }
    d.resize(std::min(d.size(), data.size()));
    reply = d;
    return d.size();
  }
  return 0;  // SET_CONFIGURATION, SET_INTERFACE, CLEAR_FEATURE and the like: accepted
}

// Runs one submitted URB against the model; returns false when the URB stays pending.
bool run_urb(Node& n, Urb& u) {
  auto* urb = reinterpret_cast<usbdevfs_urb*>(u.urb->data);
  auto* buf = reinterpret_cast<std::uint8_t*>(u.buffer->data);
  const auto length = static_cast<std::size_t>(std::max(urb->buffer_length, 0));
  if (urb->type == USBDEVFS_URB_TYPE_CONTROL) {
    if (length < 8) {
      u.status = -EINVAL;
      return true;
    }
    const std::uint8_t type = buf[0], request = buf[1];
    const auto value = static_cast<std::uint16_t>(buf[2] | buf[3] << 8);
    const auto index = static_cast<std::uint16_t>(buf[4] | buf[5] << 8);
    const std::size_t w_length = std::min<std::size_t>(buf[6] | buf[7] << 8, length - 8);
    std::vector<std::uint8_t> data(buf + 8, buf + 8 + w_length);
    std::optional<std::size_t> r;
    std::vector<std::uint8_t> reply;
    if ((type & 0x60) == 0) {
      r = standard_request(n, type, request, value, data, reply);
    } else {
      r = n.model->control(type, request, value, index, data);
      if (r && (type & 0x80)) reply.assign(data.begin(), data.begin() + std::min(*r, data.size()));
    }
    u.offset = 8;
    if (!r) {
      u.status = -EPIPE;
    } else if (type & 0x80) {
      u.reply = std::move(reply);
      u.actual_length = u.reply.size();
    } else {
      u.actual_length = w_length;
    }
    return true;
  }
  if ((urb->endpoint & 0x80) == 0) {  // bulk / interrupt OUT
    if (u.out_stalled) return false;
    const std::span<const std::uint8_t> data(buf, length);
    const std::size_t accepted = std::min(n.model->bulk_out_accepted(urb->endpoint, data), length);
    if (accepted > 0 || length == 0) n.model->bulk_out(urb->endpoint, data.first(accepted));
    u.actual_length = accepted;
    if (accepted < length) {
      u.out_stalled = true;
      return false;
    }
    return true;
  }
  auto reply = n.model->bulk_in(urb->endpoint, length);
  if (!reply) return false;
  if (reply->size() > length) {
    reply->resize(length);
    u.status = -EOVERFLOW;
  }
  u.actual_length = reply->size();
  u.reply = std::move(*reply);
  return true;
}

// Hands a finished URB back to libusb.
void reap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u) {
  auto* urb = reinterpret_cast<usbdevfs_urb*>(u.urb->data);
  auto* buf = reinterpret_cast<std::uint8_t*>(u.buffer->data);
  if (!u.reply.empty()) std::memcpy(buf + u.offset, u.reply.data(), u.reply.size());
  urb->actual_length = static_cast<int>(u.actual_length);
  urb->status = u.status;
  UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
  umockdev_ioctl_data_set_ptr(ptr, 0, u.urb);
  umockdev_ioctl_data_unref(ptr);
  umockdev_ioctl_client_complete(client, 0, 0);
  release(u);
}

}  // namespace

gboolean UmockdevBed::Impl::on_ioctl(UMockdevIoctlBase* /*handler*/, UMockdevIoctlClient* client,
                                     gpointer data) {
  auto& bed = *static_cast<UmockdevBed::Impl*>(data);
  std::lock_guard lock(bed.mutex);
  const gchar* devnode = umockdev_ioctl_client_get_devnode(client);
  Node* found = nullptr;
  for (auto& candidate : bed.nodes)
    if (devnode && candidate->dev_path == devnode) found = candidate.get();
  if (!found) return FALSE;
  Node& n = *found;
  const gulong request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);

  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
      *reinterpret_cast<guint32*>(d->data) =
          USBDEVFS_CAP_BULK_SCATTER_GATHER | USBDEVFS_CAP_BULK_CONTINUATION |
          USBDEVFS_CAP_NO_PACKET_SIZE_LIM | USBDEVFS_CAP_REAP_AFTER_DISCONNECT |
          USBDEVFS_CAP_ZERO_PACKET;
      umockdev_ioctl_data_unref(d);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_DISCONNECT_CLAIM:  // what libusb uses with auto-detach; interface comes first
    case USBDEVFS_RELEASEINTERFACE: {
      if (!n.alive) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return TRUE;
      }
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(unsigned int), nullptr);
      const unsigned int itf = *reinterpret_cast<unsigned int*>(d->data);
      umockdev_ioctl_data_unref(d);
      if (request == USBDEVFS_RELEASEINTERFACE) {
        const bool was = n.claimed.erase(itf) > 0;
        umockdev_ioctl_client_complete(client, was ? 0 : -1, was ? 0 : EINVAL);
      } else if (!n.claimed.insert(itf).second) {
        umockdev_ioctl_client_complete(client, -1, EBUSY);  // another handle holds it
      } else {
        umockdev_ioctl_client_complete(client, 0, 0);
      }
      return TRUE;
    }
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESET:
    case USBDEVFS_RESETEP:
    case USBDEVFS_SETINTERFACE:
    case USBDEVFS_SETCONFIGURATION:
      if (n.alive)
        umockdev_ioctl_client_complete(client, 0, 0);
      else
        umockdev_ioctl_client_complete(client, -1, ENODEV);
      return TRUE;
    case USBDEVFS_GETDRIVER:
    case USBDEVFS_IOCTL:
      umockdev_ioctl_client_complete(client, -1, n.alive ? ENODATA : ENODEV);
      return TRUE;
    case USBDEVFS_GET_SPEED:
      umockdev_ioctl_client_complete(client, n.endpoints.max_packet > 64 ? 3 : 2, 0);
      return TRUE;
    case USBDEVFS_SUBMITURB: {
      if (!n.alive) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return TRUE;
      }
      Urb u;
      u.urb = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      auto* urb = reinterpret_cast<usbdevfs_urb*>(u.urb->data);
      u.buffer =
          umockdev_ioctl_data_resolve(u.urb, offsetof(usbdevfs_urb, buffer),
                                      static_cast<gsize>(std::max(urb->buffer_length, 0)), nullptr);
      ++n.submitted;
      try {
        if (run_urb(n, u))
          n.completed.push_back(u);
        else
          n.pending.push_back(u);
      } catch (const DeviceError& e) {
        release(u);
        if (e.kind() == DeviceError::Kind::Disconnected) {
          kill_node(n);
          umockdev_ioctl_client_complete(client, -1, ENODEV);
        } else {
          umockdev_ioctl_client_complete(client, -1, EPIPE);
        }
        return TRUE;
      } catch (const std::exception&) {
        release(u);
        umockdev_ioctl_client_complete(client, -1, EPIPE);
        return TRUE;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      for (auto* queue : {&n.discarded, &n.completed}) {
        if (!queue->empty()) {
          Urb u = queue->front();
          queue->pop_front();
          reap(client, arg, u);
          return TRUE;
        }
      }
      // Give pending IN transfers another chance: the model may have data by now.
      for (auto it = n.pending.begin(); it != n.pending.end() && n.alive; ++it) {
        bool done = false;
        try {
          done = run_urb(n, *it);
        } catch (const DeviceError& e) {
          if (e.kind() == DeviceError::Kind::Disconnected) {
            kill_node(n);
            break;
          }
          it->status = -EPIPE;
          done = true;
        }
        if (done) {
          Urb u = *it;
          n.pending.erase(it);
          reap(client, arg, u);
          return TRUE;
        }
        break;  // keep IN transfers in order
      }
      if (!n.completed.empty()) {  // URBs ended by a disconnect
        Urb u = n.completed.front();
        n.completed.pop_front();
        reap(client, arg, u);
        return TRUE;
      }
      umockdev_ioctl_client_complete(client, -1, n.alive ? EAGAIN : ENODEV);
      return TRUE;
    }
    case USBDEVFS_DISCARDURB: {
      const auto addr = reinterpret_cast<gulong>(*reinterpret_cast<void**>(arg->data));
      for (auto it = n.pending.begin(); it != n.pending.end(); ++it) {
        if (it->urb->client_addr == addr) {
          it->status = -ENOENT;
          if (!it->out_stalled) it->actual_length = 0;  // an OUT keeps the bytes that went
          n.discarded.push_back(*it);
          n.pending.erase(it);
          ++n.bed->discarded_total;
          umockdev_ioctl_client_complete(client, 0, 0);
          return TRUE;
        }
      }
      umockdev_ioctl_client_complete(client, -1, EINVAL);
      return TRUE;
    }
    default:
      return FALSE;
  }
}

Node& UmockdevBed::Impl::plug(std::shared_ptr<UsbDeviceModel> model) {
  auto fresh = std::make_unique<Node>();
  fresh->bed = this;
  fresh->identity = model->identity();
  fresh->endpoints = model->endpoints();
  fresh->model = std::move(model);
  fresh->devnum = next_devnum++;
  char num[8];
  std::snprintf(num, sizeof num, "%03d", fresh->devnum);
  fresh->dev_path = std::string("/dev/bus/usb/001/") + num;
  fresh->sys_path = "/sys/devices/usb1/1-" + std::to_string(fresh->devnum);
  Node* added = fresh.get();
  {
    // Registered before the device appears, so that it is answered as soon as it is opened.
    std::lock_guard lock(mutex);
    nodes.push_back(std::move(fresh));
  }
  if (!umockdev_testbed_attach_ioctl(testbed, added->dev_path.c_str(), handler, nullptr))
    throw std::runtime_error("umockdev: cannot attach an ioctl handler to " + added->dev_path);
  Node* node = added;

  const UsbIdentity& id = node->identity;
  char ids[64];
  std::snprintf(ids, sizeof ids, "%x/%x/%x", id.vid, id.pid, id.bcd_device);
  char vid[8], pid[8];
  std::snprintf(vid, sizeof vid, "%04x", id.vid);
  std::snprintf(pid, sizeof pid, "%04x", id.pid);
  std::vector<std::uint8_t> descriptors = device_descriptor(id);
  const auto config = config_descriptor(id, node->endpoints);
  descriptors.insert(descriptors.end(), config.begin(), config.end());
  std::string text;
  text += "P: /devices/usb1/1-" + std::to_string(node->devnum) + "\n";
  text += std::string("N: bus/usb/001/") + num + "\n";
  text += "E: SUBSYSTEM=usb\nE: DEVTYPE=usb_device\nE: DRIVER=usb\nE: BUSNUM=001\n";
  text += std::string("E: DEVNUM=") + num + "\n";
  text += "E: DEVNAME=" + node->dev_path + "\n";
  text += std::string("E: PRODUCT=") + ids + "\n";
  text += "A: busnum=1\\n\n";
  text += "A: devnum=" + std::to_string(node->devnum) + "\\n\n";
  text += "A: bConfigurationValue=1\\n\n";
  text += std::string("A: speed=") + (node->endpoints.max_packet > 64 ? "480" : "12") + "\\n\n";
  text += std::string("A: idVendor=") + vid + "\\n\n";
  text += std::string("A: idProduct=") + pid + "\\n\n";
  text += "A: serial=" + attr_text(id.serial) + "\\n\n";
  text += "A: manufacturer=" + attr_text(id.manufacturer) + "\\n\n";
  text += "A: product=" + attr_text(id.product) + "\\n\n";
  text += "H: descriptors=" + hex(descriptors) + "\n";
  GError* error = nullptr;
  if (!umockdev_testbed_add_from_string(testbed, text.c_str(), &error)) {
    std::string msg = error ? error->message : "unknown error";
    if (error) g_error_free(error);
    throw std::runtime_error("umockdev: cannot add " + node->dev_path + ": " + msg);
  }
  return *node;
}

UmockdevBed::UmockdevBed() : impl_(std::make_unique<Impl>()) {
  impl_->testbed = umockdev_testbed_new();
  if (!impl_->testbed) throw std::runtime_error("umockdev: cannot create a testbed");
  impl_->handler = umockdev_ioctl_base_new();
  g_signal_connect_after(impl_->handler, "handle-ioctl", G_CALLBACK(&Impl::on_ioctl), impl_.get());
}

UmockdevBed::~UmockdevBed() {
  for (auto& n : impl_->nodes) {
    umockdev_testbed_detach_ioctl(impl_->testbed, n->dev_path.c_str(), nullptr);
    {
      std::lock_guard lock(impl_->mutex);
      for (auto* q : {&n->pending, &n->completed, &n->discarded})
        for (auto& u : *q) release(u);
    }
  }
  g_object_unref(impl_->handler);
  g_object_unref(impl_->testbed);
}

int UmockdevBed::add_device(std::shared_ptr<UsbDeviceModel> model) {
  return impl_->plug(std::move(model)).devnum;
}

void UmockdevBed::unplug(const std::string& serial) {
  Node* found = nullptr;
  {
    std::lock_guard lock(impl_->mutex);
    for (auto& n : impl_->nodes)
      if (n->alive && n->identity.serial == serial) found = n.get();
    if (!found) throw std::runtime_error("umockdev: no plugged device with serial " + serial);
    kill_node(*found);
  }
  umockdev_testbed_remove_device(impl_->testbed, found->sys_path.c_str());
  found->sys_path.clear();
}

void UmockdevBed::replug(const std::string& serial) {
  std::shared_ptr<UsbDeviceModel> model;
  {
    std::lock_guard lock(impl_->mutex);
    for (auto& n : impl_->nodes) {
      if (n->identity.serial != serial) continue;
      if (n->alive) kill_node(*n);  // a model-side disconnect leaves the node in place
      model = n->model;
    }
  }
  if (!model) throw std::runtime_error("umockdev: no device with serial " + serial);
  for (auto& n : impl_->nodes)
    if (n->identity.serial == serial && !n->sys_path.empty()) {
      umockdev_testbed_remove_device(impl_->testbed, n->sys_path.c_str());
      n->sys_path.clear();
    }
  impl_->plug(std::move(model));
}

std::size_t UmockdevBed::discarded_urbs() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->discarded_total;
}

std::size_t UmockdevBed::submitted_urbs(const std::string& serial) const {
  std::lock_guard lock(impl_->mutex);
  std::size_t total = 0;
  for (const auto& n : impl_->nodes)
    if (n->identity.serial == serial) total += n->submitted;
  return total;
}

}  // namespace gonio::test
