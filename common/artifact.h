// HDF5 artifact I/O (SPEC §3). Every artifact's root group carries schema, schema_version
// ("MAJOR.MINOR"), producer, params_json, inputs_json and created_utc. Writers write to a
// temporary name in the destination folder and rename on Commit(), so a failure never leaves a
// partial file under the final name. Readers refuse an unknown schema and a newer MAJOR.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace viewtour {

struct ArtifactHeader {
  std::string schema;          // "surface", "viewpoints", ...
  std::string schema_version;  // "1.0"
  std::string producer;        // "viewtour-surface 0.1.0"
  nlohmann::json params = nlohmann::json::object();  // canonical resolved options
  nlohmann::json inputs = nlohmann::json::array();   // [{role, file, sha256}]
};

// An inputs_json entry for one input file: {"role", "file" (base name), "sha256"}.
nlohmann::json InputEntry(const std::string& role, const std::string& path);

// created_utc: now, or SOURCE_DATE_EPOCH when set (reproducible runs).
std::string CreatedUtc();
// True when SOURCE_DATE_EPOCH is set: timings written to artifacts are then 0 so that the same
// inputs, options and seed give byte-identical files.
bool ReproducibleMode();
// `seconds`, or 0 in reproducible mode. Use for every wall-clock figure stored in an artifact.
double RecordedSeconds(double seconds);

class ArtifactWriter {
 public:
  ArtifactWriter(std::string final_path, const ArtifactHeader& header);
  ~ArtifactWriter();  // removes the temporary file unless committed
  ArtifactWriter(const ArtifactWriter&) = delete;
  ArtifactWriter& operator=(const ArtifactWriter&) = delete;

  // Datasets, row-major, with their shape (dims product must equal data.size()). Groups on the
  // path are created as needed. Supported T: double, float, uint8_t, uint16_t, uint32_t,
  // uint64_t, int32_t, int64_t.
  template <typename T>
  void Write(const std::string& path, const std::vector<T>& data, std::vector<uint64_t> dims);
  template <typename T>
  void Write(const std::string& path, const std::vector<T>& data) {
    Write(path, data, {static_cast<uint64_t>(data.size())});
  }

  // Root attributes.
  void Attr(const std::string& name, double value);
  void Attr(const std::string& name, long long value);
  void Attr(const std::string& name, const std::string& value);
  void Attr(const std::string& name, const char* value) { Attr(name, std::string(value)); }
  void Attr(const std::string& name, const std::vector<double>& value);

  // Closes the file and renames it to the final path.
  void Commit();
  const std::string& path() const { return final_path_; }

 private:
  long long file_ = -1;  // hid_t
  std::string final_path_;
  std::string temp_path_;
  bool committed_ = false;
};

class ArtifactReader {
 public:
  // Opens `path`, checks schema == expected_schema and MAJOR <= supported_major.
  ArtifactReader(std::string path, const std::string& expected_schema, int supported_major);
  ~ArtifactReader();
  ArtifactReader(const ArtifactReader&) = delete;
  ArtifactReader& operator=(const ArtifactReader&) = delete;

  bool HasDataset(const std::string& path) const;
  // Reads a dataset, converting to T. If `rank`/`cols` are given the shape is checked
  // (cols = 0: any). Errors name the file and the dataset.
  template <typename T>
  std::vector<T> Read(const std::string& path, std::vector<uint64_t>* dims = nullptr) const;
  template <typename T>
  std::vector<T> ReadMatrix(const std::string& path, uint64_t cols, uint64_t* rows) const;
  template <typename T>
  std::vector<T> ReadVector(const std::string& path, uint64_t expected_size) const;

  bool HasAttr(const std::string& name) const;
  double AttrDouble(const std::string& name) const;
  long long AttrInt(const std::string& name) const;
  std::string AttrString(const std::string& name) const;
  std::vector<double> AttrDoubles(const std::string& name) const;

  const std::string& path() const { return path_; }
  const std::string& schema_version() const { return schema_version_; }
  const nlohmann::json& params() const { return params_; }
  const nlohmann::json& inputs() const { return inputs_; }
  // The sha256 recorded for `role` in inputs_json, or "" when absent.
  std::string InputHash(const std::string& role) const;

 private:
  long long file_ = -1;
  std::string path_;
  std::string schema_version_;
  nlohmann::json params_;
  nlohmann::json inputs_;
};

// Throws InputError unless `child` (read from child_path) records `parent_path`'s content hash
// under `role`: "viewpoints.h5 was made from a different surface than surface.h5".
void CheckDerivedFrom(const ArtifactReader& child, const std::string& role,
                      const std::string& parent_path);

}  // namespace viewtour
