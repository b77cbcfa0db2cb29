#include "tools/runner/cache.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "common/hash.h"

namespace fs = std::filesystem;

namespace viewtour::runner {

HashMemo::HashMemo(std::string memo_path) : memo_path_(std::move(memo_path)) {
  nlohmann::json j = ReadJson(memo_path_);
  if (j.is_object()) memo_ = j;
}

std::string HashMemo::Hash(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    throw InputError(path + ": cannot read (" + std::strerror(errno) + "), expected a file");
  }
  nlohmann::json stamp = {{"size", static_cast<long long>(st.st_size)},
                          {"mtime_ns", static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL +
                                           st.st_mtim.tv_nsec},
                          {"ctime_ns", static_cast<long long>(st.st_ctim.tv_sec) * 1000000000LL +
                                           st.st_ctim.tv_nsec},
                          {"inode", static_cast<long long>(st.st_ino)}};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = memo_.find(path);
    if (it != memo_.end() && (*it)["stat"] == stamp) return (*it)["sha256"].get<std::string>();
  }
  std::string sha = Sha256File(path);
  std::lock_guard<std::mutex> lock(mutex_);
  memo_[path] = {{"stat", stamp}, {"sha256", sha}};
  dirty_ = true;
  return sha;
}

void HashMemo::Save() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!dirty_) return;
  // Forget files that no longer exist so the memo does not grow forever.
  for (auto it = memo_.begin(); it != memo_.end();) {
    std::error_code ec;
    if (!fs::exists(it.key(), ec)) it = memo_.erase(it);
    else ++it;
  }
  try {
    fs::create_directories(fs::path(memo_path_).parent_path());
    WriteJsonAtomic(memo_path_, memo_);
    dirty_ = false;
  } catch (const std::exception&) {
    // The memo only saves time; losing it is harmless.
  }
}

void HashMemo::MoveFolder(const std::string& from, const std::string& to) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string prefix = from + "/";
  nlohmann::json moved = nlohmann::json::object();
  for (auto it = memo_.begin(); it != memo_.end();) {
    if (it.key().rfind(prefix, 0) == 0) {
      moved[to + "/" + it.key().substr(prefix.size())] = it.value();
      it = memo_.erase(it);
    } else {
      ++it;
    }
  }
  for (auto& [k, v] : moved.items()) memo_[k] = v;
  dirty_ = true;
}

OutputManifest MakeManifest(const std::string& entry_dir, const std::string& output_name,
                            HashMemo& memo) {
  OutputManifest m;
  fs::path root = fs::path(entry_dir) / output_name;
  std::vector<std::string> rel;
  if (fs::is_directory(root)) {
    for (const auto& e : fs::recursive_directory_iterator(root)) {
      if (e.is_regular_file()) rel.push_back(fs::relative(e.path(), entry_dir).string());
    }
  } else if (fs::is_regular_file(root)) {
    rel.push_back(output_name);
  } else {
    throw Error(root.string() + ": the stage wrote no output");
  }
  std::sort(rel.begin(), rel.end());
  std::string lines;
  for (const auto& r : rel) {
    std::string full = (fs::path(entry_dir) / r).string();
    std::string sha = memo.Hash(full);
    m.files.push_back({{"path", r}, {"size", static_cast<long long>(fs::file_size(full))},
                       {"sha256", sha}});
    lines += r + " " + sha + "\n";
  }
  m.output_sha256 = fs::is_directory(root) ? Sha256Hex(lines) : m.files[0]["sha256"].get<std::string>();
  return m;
}

std::string VerifyEntry(const std::string& entry_dir, const nlohmann::json& status,
                        HashMemo& memo) {
  if (!status.is_object()) return "status.json missing or unreadable";
  if (status.value("state", "") != "ok") return "status.json does not record a finished run";
  if (!status.contains("outputs") || !status["outputs"].is_array()) return "no output manifest";
  for (const auto& f : status["outputs"]) {
    std::string rel = f.value("path", "");
    std::string full = (fs::path(entry_dir) / rel).string();
    std::error_code ec;
    if (!fs::is_regular_file(full, ec)) return rel + " is missing";
    long long size = static_cast<long long>(fs::file_size(full, ec));
    long long want = f.value("size", -1LL);
    if (size != want) {
      return rel + ": " + std::to_string(size) + " bytes, recorded " + std::to_string(want);
    }
    try {
      if (memo.Hash(full) != f.value("sha256", "")) return rel + ": content hash differs";
    } catch (const Error&) {
      return rel + " is unreadable";
    }
  }
  return "";
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nullptr;
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json j = nlohmann::json::parse(ss.str(), nullptr, false);
  return j.is_discarded() ? nlohmann::json() : j;
}

void WriteJsonAtomic(const std::string& path, const nlohmann::json& value) {
  std::string tmp = path + ".tmp-" + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << value.dump(2) << "\n";
    out.flush();
    if (!out) throw Error(tmp + ": cannot write");
  }
  int fd = open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    fsync(fd);
    close(fd);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(path + ": cannot rename into place: " + std::strerror(errno));
  }
}

std::string KeyOf(const nlohmann::json& material) { return Sha256Hex(material.dump()); }

FileLock::FileLock(const std::string& path) {
  fd_ = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(path + ": cannot create the lock file: " + std::strerror(errno));
  while (flock(fd_, LOCK_EX) != 0) {
    if (errno != EINTR) throw Error(path + ": cannot lock: " + std::strerror(errno));
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) close(fd_);
}

}  // namespace viewtour::runner
