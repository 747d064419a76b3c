// Warnings from the library to whoever runs it: the CLI prints them on
// stderr ("warning: ..."), a Python user or a test may collect them.
#pragma once

#include <functional>
#include <string>

namespace nlcs {

using WarningHandler = std::function<void(const std::string& message)>;

// Replaces the process-wide handler and returns the previous one; an empty
// handler restores the default, which prints "warning: <message>" on stderr.
WarningHandler SetWarningHandler(WarningHandler handler);

// Passes one line (OneLine of `message`) to the handler. Thread-safe.
void Warn(const std::string& message);

}  // namespace nlcs
