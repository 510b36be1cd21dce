#include "core/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace frame {
namespace {

std::string temporary_path(const std::string& path, const std::string& suffix) {
  return path + ".tmp." + std::to_string(::getpid()) + suffix;
}

[[noreturn]] void fail(const std::string& tmp, const std::string& what, const std::string& why) {
  ::unlink(tmp.c_str());
  throw std::runtime_error(what + ": " + why);
}

// fsync of the temporary file (closing `fd`), rename over `path`, fsync of the directory.
void commit(int fd, const std::string& tmp, const std::string& path) {
  if (::fsync(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    fail(tmp, tmp + ": fsync failed", why);
  }
  if (::close(fd) != 0) fail(tmp, tmp + ": close failed", std::strerror(errno));
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail(tmp, path + ": rename failed", std::strerror(errno));
  const std::filesystem::path target(path);
  const std::string dir = target.has_parent_path() ? target.parent_path().string() : ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0)
    throw std::runtime_error(dir + ": cannot open the directory of " + path + " to fsync it: " + std::strerror(errno));
  if (::fsync(dfd) != 0) {
    const std::string why = std::strerror(errno);
    ::close(dfd);
    throw std::runtime_error(dir + ": fsync of the directory of " + path + " failed: " + why);
  }
  ::close(dfd);
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& contents) {
  const std::string tmp = temporary_path(path, "");
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(tmp + ": cannot create: " + std::strerror(errno));
  size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "no progress";
      ::close(fd);
      fail(tmp, tmp + ": write failed", why);
    }
    done += static_cast<size_t>(n);
  }
  commit(fd, tmp, path);
}

void write_file_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write,
                       const std::string& suffix) {
  const std::string tmp = temporary_path(path, suffix);
  try {
    write(tmp);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(tmp, tmp + ": cannot open to fsync", std::strerror(errno));
  commit(fd, tmp, path);
}

}  // namespace frame
