// Writing a file so that no reader ever sees half of it, and so that it survives a power loss
// once written: every file FRAME hands to a user or reads back at restart (results.json,
// snapshot.bin, frame merge's result.json and merged.pcd, the top-down PNG) is written so.
//
// The contents go to PATH.tmp.<pid> in PATH's own directory (a rename is atomic only within
// one file system), which is fsynced, renamed over PATH, and then the directory is fsynced:
// without the first fsync a power loss can leave the new name with no content, without the
// second the rename itself may be lost. A write that fails removes its temporary file and
// throws std::runtime_error naming the path and the reason; PATH is then as it was. A writer
// killed mid-way leaves only PATH.tmp.<pid> behind (daemon/state_store.hpp removes those).
#pragma once

#include <functional>
#include <string>

namespace frame {

// Writes `contents` to `path` atomically and durably.
void write_file_atomic(const std::string& path, const std::string& contents);

// The same for a writer that goes by a path (PCL, libpng): `write` writes the whole file to
// the temporary path it is given, which ends in `suffix` (for writers that choose the format
// by the extension), and throws on failure.
void write_file_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write,
                       const std::string& suffix = "");

}  // namespace frame
