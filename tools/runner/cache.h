// The content-addressed cache (SPEC §5, docs/runner.md): <workdir>/cache/<stage>/<key>/ holds
// the stage's output, status.json (key material, output sizes and SHA-256) and log.txt.
#pragma once

#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

namespace viewtour::runner {

// SHA-256 of files with a (size, mtime, inode) memo so unchanged files are not rehashed
// (<workdir>/cache/hash-memo.json). Thread-safe. A changed stat only triggers a rehash: the
// content hash, never the stat, decides.
class HashMemo {
 public:
  explicit HashMemo(std::string memo_path);
  std::string Hash(const std::string& path);  // throws InputError when unreadable
  void Save();                                // best effort, atomic rename
  // Re-files the memo entries under folder `from` as under `to` (after a rename).
  void MoveFolder(const std::string& from, const std::string& to);

 private:
  std::string memo_path_;
  std::mutex mutex_;
  nlohmann::json memo_ = nlohmann::json::object();
  bool dirty_ = false;
};

// Output manifest of a finished stage: [{path (relative), size, sha256}] for a file or every
// file of a folder, and the output hash (the file's SHA-256, or for a folder the SHA-256 of its
// sorted "path sha256\n" lines). Downstream keys use the output hash.
struct OutputManifest {
  nlohmann::json files = nlohmann::json::array();
  std::string output_sha256;
};
OutputManifest MakeManifest(const std::string& entry_dir, const std::string& output_name,
                            HashMemo& memo);

// Checks a cache entry: status.json readable with state "ok" and every recorded output present
// with its size and hash. Returns "" when intact, else why not ("solution.h5: 812 bytes,
// recorded 40213").
std::string VerifyEntry(const std::string& entry_dir, const nlohmann::json& status,
                        HashMemo& memo);

// Reads a JSON file; null when missing or unreadable.
nlohmann::json ReadJson(const std::string& path);
// Writes JSON through a temporary name and rename; throws Error on failure.
void WriteJsonAtomic(const std::string& path, const nlohmann::json& value);

// The cache key: hex SHA-256 of the canonical key material.
std::string KeyOf(const nlohmann::json& material);

// An exclusive lock on a file (flock), released on destruction.
class FileLock {
 public:
  explicit FileLock(const std::string& path);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace viewtour::runner
