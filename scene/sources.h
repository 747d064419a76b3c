// The files a scene is read from, so that a command can refuse to write an
// output over any of them (core/files.h OutputTarget::inputs).
#pragma once

#include <string>
#include <vector>

namespace nlcs {

// `path` and every file its `include` arrays name, recursively, resolved as
// LoadScene resolves them (relative to the including file's folder). Meant
// for a scene LoadScene has accepted: a file that cannot be read or parsed
// is listed but not followed, and an include loop is followed once.
std::vector<std::string> SceneSourceFiles(const std::string& path);

}  // namespace nlcs
