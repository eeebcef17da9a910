// The identity text of a USB device (usb.hpp), used in every device error message.
#include "gonio/drivers/usb.hpp"

#include <cstdio>

namespace gonio::drivers {

std::string UsbIdentity::describe() const {
  char ids[16];
  std::snprintf(ids, sizeof ids, "%04x:%04x", vid, pid);
  std::string text = ids;
  if (!serial.empty()) text += " " + serial;
  return text;
}

}  // namespace gonio::drivers
