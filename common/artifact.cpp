#include "common/artifact.h"

#include <hdf5.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>

#include "common/error.h"
#include "common/hash.h"

namespace viewtour {
namespace fs = std::filesystem;

namespace {

struct SilenceHdf5 {
  SilenceHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
const SilenceHdf5 kSilence;

template <typename T>
hid_t NativeType();
template <> hid_t NativeType<double>() { return H5T_NATIVE_DOUBLE; }
template <> hid_t NativeType<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t NativeType<uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t NativeType<uint16_t>() { return H5T_NATIVE_UINT16; }
template <> hid_t NativeType<uint32_t>() { return H5T_NATIVE_UINT32; }
template <> hid_t NativeType<uint64_t>() { return H5T_NATIVE_UINT64; }
template <> hid_t NativeType<int32_t>() { return H5T_NATIVE_INT32; }
template <> hid_t NativeType<int64_t>() { return H5T_NATIVE_INT64; }

// File (on-disk) types: fixed little-endian so files are the same on every machine.
template <typename T>
hid_t FileType();
template <> hid_t FileType<double>() { return H5T_IEEE_F64LE; }
template <> hid_t FileType<float>() { return H5T_IEEE_F32LE; }
template <> hid_t FileType<uint8_t>() { return H5T_STD_U8LE; }
template <> hid_t FileType<uint16_t>() { return H5T_STD_U16LE; }
template <> hid_t FileType<uint32_t>() { return H5T_STD_U32LE; }
template <> hid_t FileType<uint64_t>() { return H5T_STD_U64LE; }
template <> hid_t FileType<int32_t>() { return H5T_STD_I32LE; }
template <> hid_t FileType<int64_t>() { return H5T_STD_I64LE; }

class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

hid_t NoTimesPlist(hid_t cls) {
  hid_t plist = H5Pcreate(cls);
  H5Pset_obj_track_times(plist, false);
  return plist;
}

void EnsureGroups(hid_t file, const std::string& path, const std::string& where) {
  size_t pos = 1;
  while ((pos = path.find('/', pos)) != std::string::npos) {
    std::string group = path.substr(0, pos);
    if (H5Lexists(file, group.c_str(), H5P_DEFAULT) <= 0) {
      Handle gcpl(NoTimesPlist(H5P_GROUP_CREATE), H5Pclose);
      Handle g(H5Gcreate2(file, group.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
      if (!g.ok()) throw Error(where + ": cannot create group " + group);
    }
    ++pos;
  }
}

void WriteStringAttr(hid_t obj, const std::string& name, const std::string& value,
                     const std::string& where) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), value.empty() ? 1 : value.size());
  H5Tset_strpad(type.get(), H5T_STR_NULLTERM);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle attr(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.ok() || H5Awrite(attr.get(), type.get(), value.c_str()) < 0) {
    throw Error(where + ": cannot write attribute " + name);
  }
}

template <typename T>
void WriteNumericAttr(hid_t obj, const std::string& name, const std::vector<T>& values,
                      bool scalar, const std::string& where) {
  hsize_t n = values.size();
  Handle space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle attr(H5Acreate2(obj, name.c_str(), FileType<T>(), space.get(), H5P_DEFAULT,
                         H5P_DEFAULT),
              H5Aclose);
  if (!attr.ok() || H5Awrite(attr.get(), NativeType<T>(), values.data()) < 0) {
    throw Error(where + ": cannot write attribute " + name);
  }
}

std::string FormatUtc(std::time_t t) {
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

bool ReproducibleMode() { return std::getenv("SOURCE_DATE_EPOCH") != nullptr; }

double RecordedSeconds(double seconds) { return ReproducibleMode() ? 0.0 : seconds; }

std::string CreatedUtc() {
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH")) {
    return FormatUtc(static_cast<std::time_t>(std::strtoll(epoch, nullptr, 10)));
  }
  return FormatUtc(std::time(nullptr));
}

nlohmann::json InputEntry(const std::string& role, const std::string& path) {
  return {{"role", role},
          {"file", fs::path(path).filename().string()},
          {"sha256", Sha256File(path)}};
}

// ---------------------------------------------------------------------------------------------
// Writer

ArtifactWriter::ArtifactWriter(std::string final_path, const ArtifactHeader& header)
    : final_path_(std::move(final_path)) {
  fs::path final(final_path_);
  fs::path dir = final.has_parent_path() ? final.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(final_path_ + ": output folder " + dir.string() +
                     " does not exist, expected an existing writable folder");
  }
  if (access(dir.c_str(), W_OK) != 0) {
    throw InputError(final_path_ + ": output folder " + dir.string() +
                     " is not writable, expected a writable folder");
  }
  temp_path_ = (dir / ("." + final.filename().string() + ".tmp." +
                       std::to_string(static_cast<long long>(getpid()))))
                   .string();
  Handle fcpl(NoTimesPlist(H5P_FILE_CREATE), H5Pclose);
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // Fixed format bounds: the same bytes whatever HDF5 1.10+/1.12+ writes by default.
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);
  file_ = H5Fcreate(temp_path_.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
  if (file_ < 0) throw Error(final_path_ + ": cannot create " + temp_path_);
  WriteStringAttr(file_, "schema", header.schema, final_path_);
  WriteStringAttr(file_, "schema_version", header.schema_version, final_path_);
  WriteStringAttr(file_, "producer", header.producer, final_path_);
  WriteStringAttr(file_, "params_json", header.params.dump(), final_path_);
  WriteStringAttr(file_, "inputs_json", header.inputs.dump(), final_path_);
  WriteStringAttr(file_, "created_utc", CreatedUtc(), final_path_);
}

ArtifactWriter::~ArtifactWriter() {
  if (file_ >= 0) H5Fclose(file_);
  if (!committed_ && !temp_path_.empty()) std::remove(temp_path_.c_str());
}

template <typename T>
void ArtifactWriter::Write(const std::string& path, const std::vector<T>& data,
                           std::vector<uint64_t> dims) {
  uint64_t count = 1;
  for (auto d : dims) count *= d;
  if (count != data.size()) {
    throw Error(final_path_ + ": " + path + " has " + std::to_string(data.size()) +
                " values for a shape of " + std::to_string(count));
  }
  EnsureGroups(file_, path, final_path_);
  std::vector<hsize_t> hdims(dims.begin(), dims.end());
  Handle space(H5Screate_simple(static_cast<int>(hdims.size()), hdims.data(), nullptr),
               H5Sclose);
  Handle dcpl(NoTimesPlist(H5P_DATASET_CREATE), H5Pclose);
  // Chunked + deflate for large datasets keeps city-scale coverage matrices small on disk.
  if (count >= 65536 && hdims.size() >= 1) {
    std::vector<hsize_t> chunk(hdims);
    hsize_t row_values = 1;
    for (size_t i = 1; i < chunk.size(); ++i) row_values *= chunk[i];
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(hdims[0], (1u << 16) / row_values));
    H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    H5Pset_shuffle(dcpl.get());
    H5Pset_deflate(dcpl.get(), 4);
  }
  Handle dset(H5Dcreate2(file_, path.c_str(), FileType<T>(), space.get(), H5P_DEFAULT,
                         dcpl.get(), H5P_DEFAULT),
              H5Dclose);
  if (!dset.ok()) throw Error(final_path_ + ": cannot create dataset " + path);
  if (count > 0 &&
      H5Dwrite(dset.get(), NativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    throw Error(final_path_ + ": cannot write dataset " + path + " (disk full?)");
  }
}

void ArtifactWriter::Attr(const std::string& name, double value) {
  WriteNumericAttr<double>(file_, name, {value}, true, final_path_);
}
void ArtifactWriter::Attr(const std::string& name, long long value) {
  WriteNumericAttr<int64_t>(file_, name, {static_cast<int64_t>(value)}, true, final_path_);
}
void ArtifactWriter::Attr(const std::string& name, const std::string& value) {
  WriteStringAttr(file_, name, value, final_path_);
}
void ArtifactWriter::Attr(const std::string& name, const std::vector<double>& value) {
  WriteNumericAttr<double>(file_, name, value, false, final_path_);
}

void ArtifactWriter::Commit() {
  if (committed_) return;
  if (H5Fflush(file_, H5F_SCOPE_GLOBAL) < 0 || H5Fclose(file_) < 0) {
    file_ = -1;
    throw Error(final_path_ + ": cannot finish writing " + temp_path_ + " (disk full?)");
  }
  file_ = -1;
  // Flush the data to disk before the rename makes it visible.
  if (FILE* f = std::fopen(temp_path_.c_str(), "rb+")) {
    fsync(fileno(f));
    std::fclose(f);
  }
  std::error_code ec;
  fs::rename(temp_path_, final_path_, ec);
  if (ec) throw Error(final_path_ + ": cannot rename the finished file: " + ec.message());
  committed_ = true;
}

#define VIEWTOUR_INSTANTIATE_WRITE(T)                                                       \
  template void ArtifactWriter::Write<T>(const std::string&, const std::vector<T>&,         \
                                         std::vector<uint64_t>);
VIEWTOUR_INSTANTIATE_WRITE(double)
VIEWTOUR_INSTANTIATE_WRITE(float)
VIEWTOUR_INSTANTIATE_WRITE(uint8_t)
VIEWTOUR_INSTANTIATE_WRITE(uint16_t)
VIEWTOUR_INSTANTIATE_WRITE(uint32_t)
VIEWTOUR_INSTANTIATE_WRITE(uint64_t)
VIEWTOUR_INSTANTIATE_WRITE(int32_t)
VIEWTOUR_INSTANTIATE_WRITE(int64_t)

// ---------------------------------------------------------------------------------------------
// Reader

ArtifactReader::ArtifactReader(std::string path, const std::string& expected_schema,
                               int supported_major)
    : path_(std::move(path)) {
  std::error_code ec;
  if (!fs::is_regular_file(path_, ec)) {
    throw InputError(path_ + ": no such file, expected a " + expected_schema + " artifact");
  }
  if (H5Fis_hdf5(path_.c_str()) <= 0) {
    throw InputError(path_ + ": not an HDF5 file, expected a " + expected_schema + " artifact");
  }
  file_ = H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file_ < 0) throw InputError(path_ + ": cannot open as HDF5");
  if (!HasAttr("schema") || !HasAttr("schema_version")) {
    throw InputError(path_ + ": no schema attribute, expected a viewtour " + expected_schema +
                     " artifact");
  }
  std::string schema = AttrString("schema");
  if (schema != expected_schema) {
    throw InputError(path_ + ": schema is '" + schema + "', expected '" + expected_schema + "'");
  }
  schema_version_ = AttrString("schema_version");
  int major = std::atoi(schema_version_.c_str());
  if (major > supported_major) {
    throw InputError(path_ + ": schema_version " + schema_version_ +
                     " is newer than this build reads (major " +
                     std::to_string(supported_major) + "); update viewtour");
  }
  params_ = HasAttr("params_json") ? nlohmann::json::parse(AttrString("params_json"), nullptr,
                                                           false)
                                   : nlohmann::json::object();
  inputs_ = HasAttr("inputs_json") ? nlohmann::json::parse(AttrString("inputs_json"), nullptr,
                                                           false)
                                   : nlohmann::json::array();
  if (params_.is_discarded() || inputs_.is_discarded()) {
    throw InputError(path_ + ": params_json or inputs_json is not valid JSON");
  }
}

ArtifactReader::~ArtifactReader() {
  if (file_ >= 0) H5Fclose(file_);
}

bool ArtifactReader::HasDataset(const std::string& path) const {
  // Check each link on the path so a missing group is not an error.
  size_t pos = 1;
  while (true) {
    pos = path.find('/', pos);
    std::string prefix = pos == std::string::npos ? path : path.substr(0, pos);
    if (H5Lexists(file_, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (pos == std::string::npos) return true;
    ++pos;
  }
}

template <typename T>
std::vector<T> ArtifactReader::Read(const std::string& path, std::vector<uint64_t>* dims) const {
  if (!HasDataset(path)) throw InputError(path_ + ": missing dataset " + path);
  Handle dset(H5Dopen2(file_, path.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dset.ok()) throw InputError(path_ + ": cannot open dataset " + path);
  Handle space(H5Dget_space(dset.get()), H5Sclose);
  int rank = H5Sget_simple_extent_ndims(space.get());
  std::vector<hsize_t> hdims(std::max(rank, 0));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), hdims.data(), nullptr);
  uint64_t count = 1;
  for (auto d : hdims) count *= d;
  {
    Handle type(H5Dget_type(dset.get()), H5Tclose);
    H5T_class_t cls = H5Tget_class(type.get());
    bool want_float = std::is_floating_point<T>::value;
    if ((cls == H5T_FLOAT) != want_float || (cls != H5T_FLOAT && cls != H5T_INTEGER)) {
      throw InputError(path_ + ": " + path + " has the wrong element type, expected " +
                       (want_float ? "floating point" : "integer"));
    }
  }
  std::vector<T> data(count);
  if (count > 0 &&
      H5Dread(dset.get(), NativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    throw InputError(path_ + ": cannot read dataset " + path + " (corrupt file?)");
  }
  if (dims) dims->assign(hdims.begin(), hdims.end());
  return data;
}

template <typename T>
std::vector<T> ArtifactReader::ReadMatrix(const std::string& path, uint64_t cols,
                                          uint64_t* rows) const {
  std::vector<uint64_t> dims;
  std::vector<T> data = Read<T>(path, &dims);
  if (dims.size() != 2) {
    throw InputError(path_ + ": " + path + " has rank " + std::to_string(dims.size()) +
                     ", expected a matrix");
  }
  if (cols != 0 && dims[1] != cols) {
    throw InputError(path_ + ": " + path + " has " + std::to_string(dims[1]) +
                     " columns, expected " + std::to_string(cols));
  }
  if (rows) *rows = dims[0];
  return data;
}

template <typename T>
std::vector<T> ArtifactReader::ReadVector(const std::string& path, uint64_t expected_size) const {
  std::vector<uint64_t> dims;
  std::vector<T> data = Read<T>(path, &dims);
  if (dims.size() != 1 || dims[0] != expected_size) {
    throw InputError(path_ + ": " + path + " has " + std::to_string(data.size()) +
                     " values, expected " + std::to_string(expected_size));
  }
  return data;
}

#define VIEWTOUR_INSTANTIATE_READ(T)                                                        \
  template std::vector<T> ArtifactReader::Read<T>(const std::string&, std::vector<uint64_t>*) \
      const;                                                                                \
  template std::vector<T> ArtifactReader::ReadMatrix<T>(const std::string&, uint64_t,        \
                                                        uint64_t*) const;                   \
  template std::vector<T> ArtifactReader::ReadVector<T>(const std::string&, uint64_t) const;
VIEWTOUR_INSTANTIATE_READ(double)
VIEWTOUR_INSTANTIATE_READ(float)
VIEWTOUR_INSTANTIATE_READ(uint8_t)
VIEWTOUR_INSTANTIATE_READ(uint16_t)
VIEWTOUR_INSTANTIATE_READ(uint32_t)
VIEWTOUR_INSTANTIATE_READ(uint64_t)
VIEWTOUR_INSTANTIATE_READ(int32_t)
VIEWTOUR_INSTANTIATE_READ(int64_t)

bool ArtifactReader::HasAttr(const std::string& name) const {
  return H5Aexists(file_, name.c_str()) > 0;
}

namespace {
template <typename T>
std::vector<T> ReadNumericAttr(hid_t file, const std::string& name, const std::string& where) {
  Handle attr(H5Aopen(file, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!attr.ok()) throw InputError(where + ": missing attribute " + name);
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  hssize_t n = H5Sget_simple_extent_npoints(space.get());
  std::vector<T> values(std::max<hssize_t>(n, 0));
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  if (H5Tget_class(type.get()) == H5T_STRING ||
      H5Aread(attr.get(), NativeType<T>(), values.data()) < 0) {
    throw InputError(where + ": attribute " + name + " is not numeric");
  }
  return values;
}
}  // namespace

double ArtifactReader::AttrDouble(const std::string& name) const {
  auto v = ReadNumericAttr<double>(file_, name, path_);
  if (v.size() != 1) throw InputError(path_ + ": attribute " + name + " is not a scalar");
  return v[0];
}

long long ArtifactReader::AttrInt(const std::string& name) const {
  auto v = ReadNumericAttr<int64_t>(file_, name, path_);
  if (v.size() != 1) throw InputError(path_ + ": attribute " + name + " is not a scalar");
  return v[0];
}

std::vector<double> ArtifactReader::AttrDoubles(const std::string& name) const {
  return ReadNumericAttr<double>(file_, name, path_);
}

std::string ArtifactReader::AttrString(const std::string& name) const {
  Handle attr(H5Aopen(file_, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!attr.ok()) throw InputError(path_ + ": missing attribute " + name);
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) {
    throw InputError(path_ + ": attribute " + name + " is not a string");
  }
  if (H5Tis_variable_str(type.get()) > 0) {
    char* value = nullptr;
    Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem.get(), H5T_VARIABLE);
    H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
    if (H5Aread(attr.get(), mem.get(), &value) < 0) {
      throw InputError(path_ + ": cannot read attribute " + name);
    }
    std::string out = value ? value : "";
    H5free_memory(value);
    return out;
  }
  size_t size = H5Tget_size(type.get());
  std::string buffer(size + 1, '\0');
  if (H5Aread(attr.get(), type.get(), buffer.data()) < 0) {
    throw InputError(path_ + ": cannot read attribute " + name);
  }
  return std::string(buffer.c_str());
}

std::string ArtifactReader::InputHash(const std::string& role) const {
  if (!inputs_.is_array()) return "";
  for (const auto& entry : inputs_) {
    if (entry.value("role", "") == role) return entry.value("sha256", "");
  }
  return "";
}

void CheckDerivedFrom(const ArtifactReader& child, const std::string& role,
                      const std::string& parent_path) {
  std::string recorded = child.InputHash(role);
  if (recorded.empty()) {
    throw InputError(child.path() + ": records no '" + role + "' input, expected one made from " +
                     parent_path);
  }
  if (recorded != Sha256File(parent_path)) {
    throw InputError(child.path() + " was made from a different " + role + " than " +
                     parent_path + " (content hash differs)");
  }
}

}  // namespace viewtour
