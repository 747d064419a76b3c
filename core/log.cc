#include "core/log.h"

#include <iostream>
#include <mutex>

#include "core/format.h"

namespace nlcs {
namespace {

std::mutex& HandlerMutex() {
  static std::mutex m;
  return m;
}
WarningHandler& Handler() {
  static WarningHandler h;
  return h;
}

}  // namespace

WarningHandler SetWarningHandler(WarningHandler handler) {
  std::lock_guard<std::mutex> lock(HandlerMutex());
  WarningHandler previous = std::move(Handler());
  Handler() = std::move(handler);
  return previous;
}

void Warn(const std::string& message) {
  const std::string line = OneLine(message);
  std::lock_guard<std::mutex> lock(HandlerMutex());
  if (Handler()) {
    Handler()(line);
  } else {
    std::cerr << "warning: " << line << "\n";
  }
}

}  // namespace nlcs
