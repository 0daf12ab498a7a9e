// Typed errors that carry the place of the problem (file, frame, line, byte offset).
// The library throws these and never prints or exits; the CLI turns them into one line.
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

namespace cg {

/// Where in an input something happened. Fields left at -1 / empty are unknown.
struct Place {
    std::string file;
    std::int64_t frame = -1; ///< 0-based frame index
    std::int64_t line = -1;  ///< 1-based line number (text formats)
    std::int64_t byte = -1;  ///< byte offset from the start of the (uncompressed) stream

    /// "file.dump, frame 3, line 4012, byte 99812"
    std::string describe() const;
};

class Error : public std::runtime_error {
  public:
    explicit Error(const std::string& what) : std::runtime_error(what) {}
};

/// The file cannot be opened, read or written.
class FileError : public Error {
  public:
    FileError(const std::string& path, const std::string& why);
};

/// The content of a file is not what its format requires.
class FormatError : public Error {
  public:
    FormatError(Place place, const std::string& why);
    const Place& place() const { return place_; }

  private:
    Place place_;
};

/// The user's options or request are invalid.
class InputError : public Error {
  public:
    using Error::Error;
};

/// A computation cannot produce a meaningful number.
class NumericalError : public Error {
  public:
    using Error::Error;
};

/// Where the library sends warnings (a truncated file, a fallback used). The CLI prints them.
using WarningHandler = std::function<void(const std::string&)>;

/// Where long reads report how far they are: frames done, bytes of the file read and its size
/// (0 when unknown, as for compressed streams). The CLI shows it as one line on a terminal.
using ProgressHandler =
    std::function<void(std::size_t frames, std::uint64_t bytes_done, std::uint64_t bytes_total)>;

} // namespace cg
