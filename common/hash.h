// Content hashing (SHA-256 through OpenSSL) for inputs_json and the runner's cache keys.
#pragma once

#include <string>

namespace viewtour {

// Lower-case hex SHA-256 of a file's bytes. Throws InputError when the file cannot be read.
std::string Sha256File(const std::string& path);

// Lower-case hex SHA-256 of a byte string.
std::string Sha256Hex(const std::string& bytes);

}  // namespace viewtour
