#include "kinmocap/io/session_store.h"

#include "kinmocap/io/body_codec.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sqlite3.h>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

using internal::LoadF32;
using internal::LoadF64;
using internal::LoadLe;
using internal::StoreF32;
using internal::StoreF64;
using internal::StoreLe;
namespace fs = std::filesystem;

constexpr std::string_view kFormatName = "kinmocap session";
constexpr std::size_t kMaxSerialBytes = 256;  // factory calibration blob: Metadata.SerialId

// ----------------------------------------------------------------------------- schema (docs/formats.md).
constexpr const char* kSchema = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE devices(
  device_index INTEGER PRIMARY KEY, serial TEXT NOT NULL, role TEXT NOT NULL,
  subordinate_delay_off_master_us INTEGER NOT NULL, depth_delay_off_color_us INTEGER NOT NULL,
  depth_mode TEXT NOT NULL, color_resolution TEXT NOT NULL, fps REAL NOT NULL, source TEXT NOT NULL,
  notes_json TEXT NOT NULL, factory_calibration BLOB);
CREATE TABLE frames(
  device_index INTEGER NOT NULL, sequence INTEGER NOT NULL, device_timestamp_us INTEGER NOT NULL,
  host_timestamp_us INTEGER NOT NULL, tracker_latency_us INTEGER NOT NULL, body_count INTEGER NOT NULL,
  bodies BLOB NOT NULL);
CREATE INDEX frames_by_device ON frames(device_index, sequence);
CREATE TABLE imu(
  device_index INTEGER NOT NULL, first_acc_timestamp_us INTEGER NOT NULL, sample_count INTEGER NOT NULL,
  samples BLOB NOT NULL);
CREATE INDEX imu_by_device ON imu(device_index);
CREATE TABLE events(
  event_index INTEGER PRIMARY KEY, host_timestamp_us INTEGER NOT NULL, device_index INTEGER NOT NULL,
  kind TEXT NOT NULL, count INTEGER NOT NULL, text TEXT NOT NULL);
CREATE TABLE sets(
  set_index INTEGER PRIMARY KEY, timestamp_us INTEGER NOT NULL, max_residual_us INTEGER NOT NULL,
  host_timestamp_us INTEGER NOT NULL, decision TEXT NOT NULL, sequence BLOB NOT NULL);
CREATE TABLE fused(
  set_index INTEGER PRIMARY KEY, timestamp_us INTEGER NOT NULL, devices_present INTEGER NOT NULL,
  body_count INTEGER NOT NULL, bodies BLOB NOT NULL);
CREATE TABLE rig_calibration(id INTEGER PRIMARY KEY CHECK (id = 1), json TEXT NOT NULL);
)sql";

constexpr std::array<std::pair<RigEventKind, std::string_view>, 7> kEventKinds = {{
    {RigEventKind::kStarted, "started"},
    {RigEventKind::kLost, "lost"},
    {RigEventKind::kRejoined, "rejoined"},
    {RigEventKind::kDrop, "drop"},
    {RigEventKind::kWarning, "warning"},
    {RigEventKind::kError, "error"},
    {RigEventKind::kStopped, "stopped"},
}};

std::string_view EventKindName(RigEventKind kind) {
  for (const auto& [k, name] : kEventKinds) {
    if (k == kind) return name;
  }
  return "warning";
}
std::optional<RigEventKind> EventKindFromName(std::string_view name) {
  for (const auto& [k, n] : kEventKinds) {
    if (n == name) return k;
  }
  return std::nullopt;
}

// ----------------------------------------------------------------------------- SQLite helpers.
struct DbCloser {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
using Db = std::unique_ptr<sqlite3, DbCloser>;

class Statement {
 public:
  Statement() = default;
  Statement(Statement&& other) noexcept : stmt_(std::exchange(other.stmt_, nullptr)) {}
  Statement& operator=(Statement&& other) noexcept {
    std::swap(stmt_, other.stmt_);
    return *this;
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  static StatusOr<Statement> Prepare(sqlite3* db, std::string_view sql) {
    Statement s;
    if (sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &s.stmt_, nullptr) != SQLITE_OK) {
      return InternalError(std::string(sqlite3_errmsg(db)));
    }
    return s;
  }
  sqlite3_stmt* get() const { return stmt_; }
  void Int(int i, std::int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void Real(int i, double v) { sqlite3_bind_double(stmt_, i, v); }
  void Text(int i, std::string_view v) {
    sqlite3_bind_text64(stmt_, i, v.data(), v.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  }
  void Blob(int i, std::string_view v) {
    sqlite3_bind_blob64(stmt_, i, v.empty() ? "" : v.data(), v.size(), SQLITE_TRANSIENT);
  }
  void Null(int i) { sqlite3_bind_null(stmt_, i); }
  // Runs an insert/update: the SQLite result code (SQLITE_DONE on success); resets the statement.
  int Run() {
    const int rc = sqlite3_step(stmt_);
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    return rc;
  }
  std::int64_t ColInt(int i) const { return sqlite3_column_int64(stmt_, i); }
  double ColReal(int i) const { return sqlite3_column_double(stmt_, i); }
  std::string ColText(int i) const {
    const auto* text = sqlite3_column_text(stmt_, i);
    return text == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(text));
  }
  std::string_view ColBlob(int i) const {
    const void* data = sqlite3_column_blob(stmt_, i);
    const int size = sqlite3_column_bytes(stmt_, i);
    return data == nullptr ? std::string_view() : std::string_view(static_cast<const char*>(data), size);
  }
  bool ColIsNull(int i) const { return sqlite3_column_type(stmt_, i) == SQLITE_NULL; }

 private:
  sqlite3_stmt* stmt_ = nullptr;
};

// ----------------------------------------------------------------------------- blob helpers.
const unsigned char* Bytes(std::string_view blob) {
  return reinterpret_cast<const unsigned char*>(blob.data());
}

Status SizeNotMultiple(std::string_view blob, std::size_t record, const char* what) {
  return DataLossError("size " + std::to_string(blob.size()) + " is not a multiple of " +
                       std::to_string(record) + " (" + what + ")");
}

unsigned char* StoreRigid(unsigned char* p, const Rigid3d& t) {
  p = StoreF64(p, t.rotation.w());
  p = StoreF64(p, t.rotation.x());
  p = StoreF64(p, t.rotation.y());
  p = StoreF64(p, t.rotation.z());
  for (int i = 0; i < 3; ++i) p = StoreF64(p, t.translation_mm[i]);
  return p;
}
const unsigned char* LoadRigid(const unsigned char* p, Rigid3d* t) {
  // Assigned, not constructed: the constructor would re-normalize (not bit-exact).
  t->rotation = Eigen::Quaterniond(LoadF64(p), LoadF64(p + 8), LoadF64(p + 16), LoadF64(p + 24));
  t->translation_mm = Eigen::Vector3d(LoadF64(p + 32), LoadF64(p + 40), LoadF64(p + 48));
  return p + 56;
}
constexpr std::size_t kRigidBytes = 7 * 8;
constexpr std::size_t kRawCameraBytes = 2 * 4 + 15 * 8 + 1 + kRigidBytes;  // 185

unsigned char* StoreRawCamera(unsigned char* p, const RawCameraCalibration& c) {
  p = StoreLe<std::int32_t>(p, c.sensor_width);
  p = StoreLe<std::int32_t>(p, c.sensor_height);
  for (const double v : {c.cx, c.cy, c.fx, c.fy}) p = StoreF64(p, v);
  for (const double v : c.k) p = StoreF64(p, v);
  for (const double v : {c.codx, c.cody, c.p1, c.p2, c.metric_radius}) p = StoreF64(p, v);
  *p++ = static_cast<unsigned char>(c.model);
  return StoreRigid(p, c.camera_from_depth);
}
std::optional<std::string> LoadRawCamera(const unsigned char* p, RawCameraCalibration* c) {
  c->sensor_width = LoadLe<std::int32_t>(p);
  c->sensor_height = LoadLe<std::int32_t>(p + 4);
  p += 8;
  for (double* v : {&c->cx, &c->cy, &c->fx, &c->fy}) {
    *v = LoadF64(p);
    p += 8;
  }
  for (double& v : c->k) {
    v = LoadF64(p);
    p += 8;
  }
  for (double* v : {&c->codx, &c->cody, &c->p1, &c->p2, &c->metric_radius}) {
    *v = LoadF64(p);
    p += 8;
  }
  const unsigned char model = *p++;
  if (model > static_cast<unsigned char>(DistortionModel::kPolynomial3K)) {
    return "distortion model " + std::to_string(model) + " not in 0..3";
  }
  c->model = static_cast<DistortionModel>(model);
  LoadRigid(p, &c->camera_from_depth);
  return std::nullopt;
}

// ----------------------------------------------------------------------------- paths.
fs::path SideFile(const fs::path& path, const char* suffix) { return fs::path(path.string() + suffix); }

// "file:" URI of a path (RFC 3986 percent-encoding of everything but unreserved characters and '/').
std::string FileUri(const fs::path& path, std::string_view query) {
  const std::string absolute = fs::absolute(path).lexically_normal().string();
  std::string uri = "file:";
  for (const unsigned char c : absolute) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '.' || c == '_' || c == '~') {
      uri += static_cast<char>(c);
    } else {
      char escaped[4];
      std::snprintf(escaped, sizeof(escaped), "%%%02X", c);
      uri += escaped;
    }
  }
  uri += "?";
  uri += query;
  return uri;
}

StatusOr<Db> OpenDb(const std::string& name, int flags, const fs::path& path_for_errors) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(name.c_str(), &raw, flags, nullptr);
  Db db(raw);
  if (rc != SQLITE_OK) {
    return UnavailableError(path_for_errors.string() + ": cannot open (" +
                            (raw != nullptr ? sqlite3_errmsg(raw) : sqlite3_errstr(rc)) + ")");
  }
  sqlite3_extended_result_codes(raw, 1);
  return db;
}

int Exec(sqlite3* db, const char* sql) { return sqlite3_exec(db, sql, nullptr, nullptr, nullptr); }

// The frames of one device, read from the database as they are asked for.
constexpr const char* kFramesQuery =
    "SELECT rowid, sequence, device_timestamp_us, host_timestamp_us, tracker_latency_us, body_count, bodies "
    "FROM frames WHERE device_index = ? ORDER BY sequence, rowid";

}  // namespace

// ============================================================================= blob codecs.
namespace internal {

std::string EncodeBodiesBlob(const std::vector<Body>& bodies) {
  std::string out(bodies.size() * kBodyStreamBodyBytes, '\0');
  auto* p = reinterpret_cast<unsigned char*>(out.data());
  for (const Body& body : bodies) p = EncodeBody(body, p);
  return out;
}

Status DecodeBodiesBlob(std::string_view blob, std::vector<Body>* bodies) {
  if (blob.size() % kBodyStreamBodyBytes != 0) return SizeNotMultiple(blob, kBodyStreamBodyBytes, "one body");
  const std::size_t count = blob.size() / kBodyStreamBodyBytes;
  if (count > 32) return DataLossError(std::to_string(count) + " bodies, at most 32 per frame");
  bodies->resize(count);
  for (std::size_t b = 0; b < count; ++b) {
    if (const auto error = DecodeBody(Bytes(blob) + b * kBodyStreamBodyBytes, &(*bodies)[b])) {
      return DataLossError("body " + std::to_string(b) + " " + error->message);
    }
  }
  return Status::Ok();
}

std::string EncodeFusedBodiesBlob(const std::vector<FusedBody>& bodies) {
  std::string out(bodies.size() * kFusedBodyBytes, '\0');
  auto* p = reinterpret_cast<unsigned char*>(out.data());
  for (const FusedBody& body : bodies) {
    p = StoreLe<std::uint32_t>(p, body.person_id);
    for (const FusedJoint& joint : body.joints) {
      for (int i = 0; i < 3; ++i) p = StoreF32(p, joint.position_mm[i]);
      p = StoreF32(p, joint.orientation.w());
      p = StoreF32(p, joint.orientation.x());
      p = StoreF32(p, joint.orientation.y());
      p = StoreF32(p, joint.orientation.z());
      *p++ = static_cast<unsigned char>(joint.confidence);
      p = StoreLe<std::uint32_t>(p, joint.contributing_devices);
      p = StoreLe<std::uint32_t>(p, joint.rejected_devices);
      p = StoreF32(p, joint.sigma_mm);
      *p++ = joint.predicted ? 1 : 0;
    }
  }
  return out;
}

Status DecodeFusedBodiesBlob(std::string_view blob, std::vector<FusedBody>* bodies) {
  if (blob.size() % kFusedBodyBytes != 0) return SizeNotMultiple(blob, kFusedBodyBytes, "one fused body");
  const std::size_t count = blob.size() / kFusedBodyBytes;
  bodies->resize(count);
  const unsigned char* p = Bytes(blob);
  for (std::size_t b = 0; b < count; ++b) {
    FusedBody& body = (*bodies)[b];
    body.person_id = LoadLe<std::uint32_t>(p);
    p += 4;
    for (int j = 0; j < kNumJoints; ++j) {
      FusedJoint& joint = body.joints[j];
      const auto where = [&] {
        return "fused body " + std::to_string(b) + " joint " + std::string(JointName(JointFromIndex(j))) +
               ": ";
      };
      joint.position_mm = Eigen::Vector3f(LoadF32(p), LoadF32(p + 4), LoadF32(p + 8));
      joint.orientation =
          Eigen::Quaternionf(LoadF32(p + 12), LoadF32(p + 16), LoadF32(p + 20), LoadF32(p + 24));
      const unsigned char confidence = p[28];
      if (confidence >= kNumConfidenceLevels) {
        return DataLossError(where() + "confidence " + std::to_string(confidence) + " not in 0..3");
      }
      joint.confidence = static_cast<Confidence>(confidence);
      joint.contributing_devices = LoadLe<std::uint32_t>(p + 29);
      joint.rejected_devices = LoadLe<std::uint32_t>(p + 33);
      joint.sigma_mm = LoadF32(p + 37);
      const unsigned char predicted = p[41];
      if (predicted > 1)
        return DataLossError(where() + "predicted " + std::to_string(predicted) + " not 0 or 1");
      joint.predicted = predicted == 1;
      p += kFusedJointBytes;
    }
  }
  return Status::Ok();
}

std::string EncodeImuBlob(const std::vector<LiveImuSample>& samples) {
  std::string out(samples.size() * kImuSampleBytes, '\0');
  auto* p = reinterpret_cast<unsigned char*>(out.data());
  for (const LiveImuSample& s : samples) {
    p = StoreLe<std::int64_t>(p, s.acc_timestamp_us);
    for (int i = 0; i < 3; ++i) p = StoreF32(p, s.acc_mps2[i]);
    p = StoreLe<std::int64_t>(p, s.gyro_timestamp_us);
    for (int i = 0; i < 3; ++i) p = StoreF32(p, s.gyro_radps[i]);
    p = StoreF32(p, s.temperature_c);
  }
  return out;
}

Status DecodeImuBlob(std::string_view blob, int device_index, std::vector<LiveImuSample>* samples) {
  if (blob.size() % kImuSampleBytes != 0) return SizeNotMultiple(blob, kImuSampleBytes, "one IMU sample");
  const std::size_t count = blob.size() / kImuSampleBytes;
  samples->reserve(samples->size() + count);
  const unsigned char* p = Bytes(blob);
  for (std::size_t i = 0; i < count; ++i, p += kImuSampleBytes) {
    LiveImuSample& s = samples->emplace_back();
    s.device_index = device_index;
    s.acc_timestamp_us = LoadLe<std::int64_t>(p);
    s.acc_mps2 = Eigen::Vector3f(LoadF32(p + 8), LoadF32(p + 12), LoadF32(p + 16));
    s.gyro_timestamp_us = LoadLe<std::int64_t>(p + 20);
    s.gyro_radps = Eigen::Vector3f(LoadF32(p + 28), LoadF32(p + 32), LoadF32(p + 36));
    s.temperature_c = LoadF32(p + 40);
  }
  return Status::Ok();
}

std::string EncodeSequenceBlob(const std::vector<std::int64_t>& sequence) {
  std::string out(sequence.size() * 8, '\0');
  auto* p = reinterpret_cast<unsigned char*>(out.data());
  for (const std::int64_t s : sequence) p = StoreLe<std::int64_t>(p, s);
  return out;
}

Status DecodeSequenceBlob(std::string_view blob, std::vector<std::int64_t>* sequence) {
  if (blob.size() % 8 != 0) return SizeNotMultiple(blob, 8, "one i64 per device");
  if (blob.size() / 8 > static_cast<std::size_t>(kMaxDevices)) {
    return DataLossError(std::to_string(blob.size() / 8) + " devices, at most " +
                         std::to_string(kMaxDevices));
  }
  sequence->resize(blob.size() / 8);
  for (std::size_t i = 0; i < sequence->size(); ++i)
    (*sequence)[i] = LoadLe<std::int64_t>(Bytes(blob) + 8 * i);
  return Status::Ok();
}

std::string EncodeFactoryCalibrationBlob(const FactoryCalibration& calibration) {
  THROW_CHECK(calibration.serial.size() <= kMaxSerialBytes, "factory calibration serial too long");
  std::string out(4 + calibration.serial.size() + 2 * kRawCameraBytes + kRigidBytes, '\0');
  auto* p = reinterpret_cast<unsigned char*>(out.data());
  p = StoreLe<std::uint32_t>(p, static_cast<std::uint32_t>(calibration.serial.size()));
  std::memcpy(p, calibration.serial.data(), calibration.serial.size());
  p += calibration.serial.size();
  p = StoreRawCamera(p, calibration.depth);
  p = StoreRawCamera(p, calibration.color);
  StoreRigid(p, calibration.color_from_depth);
  return out;
}

StatusOr<FactoryCalibration> DecodeFactoryCalibrationBlob(std::string_view blob) {
  if (blob.size() < 4) return DataLossError("size " + std::to_string(blob.size()) + ", expected at least 4");
  const std::uint32_t serial_bytes = LoadLe<std::uint32_t>(Bytes(blob));
  if (serial_bytes > kMaxSerialBytes) {
    return DataLossError("serial length " + std::to_string(serial_bytes) + " is more than " +
                         std::to_string(kMaxSerialBytes));
  }
  const std::size_t expected = 4 + serial_bytes + 2 * kRawCameraBytes + kRigidBytes;
  if (blob.size() != expected) {
    return DataLossError("size " + std::to_string(blob.size()) + ", expected " + std::to_string(expected));
  }
  FactoryCalibration calibration;
  calibration.serial = std::string(blob.substr(4, serial_bytes));
  const unsigned char* p = Bytes(blob) + 4 + serial_bytes;
  if (auto error = LoadRawCamera(p, &calibration.depth)) return DataLossError("depth camera: " + *error);
  if (auto error = LoadRawCamera(p + kRawCameraBytes, &calibration.color)) {
    return DataLossError("colour camera: " + *error);
  }
  LoadRigid(p + 2 * kRawCameraBytes, &calibration.color_from_depth);
  return calibration;
}

}  // namespace internal

std::string CurrentUtcIso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

bool IsSessionPath(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return extension == kSessionExtension;
}

void SessionWriterOptions::Check() const {
  THROW_CHECK(commit_interval_s > 0.0 && commit_interval_s <= 1.0, "commit_interval_s must be in (0, 1] s");
  THROW_CHECK_GE(max_bytes, 0, "max_bytes must be >= 0 (0: no limit)");
}

// ============================================================================= writer.
class SessionWriter::Impl {
 public:
  struct Batch {
    std::vector<LiveBodyFrame> frames;
    std::vector<LiveImuSample> imu;
    std::vector<RigEvent> events;
    std::vector<SessionSet> sets;
    std::vector<std::pair<std::int64_t, FusedFrame>> fused;
    std::optional<RigCalibration> rig;
    bool empty() const {
      return frames.empty() && imu.empty() && events.empty() && sets.empty() && fused.empty() && !rig;
    }
  };

  Impl(fs::path path, Db db, int num_devices, SessionWriterOptions options)
      : path_(std::move(path)), db_(std::move(db)), num_devices_(num_devices), options_(options) {}

  ~Impl() {
    if (thread_.joinable()) StopThread();
  }

  Status Prepare() {
    const auto prepare = [&](Statement* s, const char* sql) -> Status {
      StatusOr<Statement> prepared = Statement::Prepare(db_.get(), sql);
      if (!prepared.ok()) return prepared.status().WithPrefix(path_.string());
      *s = std::move(prepared).value();
      return Status::Ok();
    };
    KINMOCAP_RETURN_IF_ERROR(prepare(&insert_frame_,
                                     "INSERT INTO frames(device_index, sequence, device_timestamp_us, "
                                     "host_timestamp_us, tracker_latency_us, body_count, bodies) "
                                     "VALUES (?, ?, ?, ?, ?, ?, ?)"));
    KINMOCAP_RETURN_IF_ERROR(prepare(
        &insert_imu_,
        "INSERT INTO imu(device_index, first_acc_timestamp_us, sample_count, samples) VALUES (?, ?, ?, ?)"));
    KINMOCAP_RETURN_IF_ERROR(prepare(
        &insert_event_,
        "INSERT INTO events(host_timestamp_us, device_index, kind, count, text) VALUES (?, ?, ?, ?, ?)"));
    KINMOCAP_RETURN_IF_ERROR(prepare(&insert_set_,
                                     "INSERT OR REPLACE INTO sets(set_index, timestamp_us, max_residual_us, "
                                     "host_timestamp_us, decision, sequence) VALUES (?, ?, ?, ?, ?, ?)"));
    KINMOCAP_RETURN_IF_ERROR(prepare(&insert_fused_,
                                     "INSERT OR REPLACE INTO fused(set_index, timestamp_us, devices_present, "
                                     "body_count, bodies) VALUES (?, ?, ?, ?, ?)"));
    KINMOCAP_RETURN_IF_ERROR(
        prepare(&insert_rig_, "INSERT OR REPLACE INTO rig_calibration(id, json) VALUES (1, ?)"));
    return Status::Ok();
  }

  void Start() {
    thread_ = std::thread([this] { Loop(); });
  }

  template <typename F>
  void Append(F&& add) {
    {
      std::lock_guard lock(mutex_);
      if (stopped_ || failed_) return;
      add(pending_);
    }
  }

  Status status() const {
    std::lock_guard lock(mutex_);
    return status_;
  }
  Stats stats() const {
    std::lock_guard lock(mutex_);
    return stats_;
  }

  Status Finish(std::string_view state) {
    if (finished_) return status();
    finished_ = true;
    StopThread();  // commits what is pending
    Status result = status();
    std::string final_state(state);
    if (!result.ok() && final_state == "complete") final_state = "stopped: " + result.message();
    // The state, even after a write error (best effort: a one-row update rarely needs a new page).
    const int rc = UpdateState(final_state);
    if (rc != SQLITE_DONE && result.ok()) result = WriteError(rc, "writing the state");
    // Back to a rollback journal: checkpoints everything and removes the -wal and -shm files.
    if (Exec(db_.get(), "PRAGMA journal_mode=DELETE") != SQLITE_OK && result.ok()) {
      result = WriteError(sqlite3_extended_errcode(db_.get()), "closing");
    }
    for (Statement* s :
         {&insert_frame_, &insert_imu_, &insert_event_, &insert_set_, &insert_fused_, &insert_rig_}) {
      *s = Statement();
    }
    db_.reset();
    return result;
  }

  int UpdateState(const std::string& state) {
    StatusOr<Statement> update =
        Statement::Prepare(db_.get(), "UPDATE meta SET value = ? WHERE key = 'state'");
    if (!update.ok()) return SQLITE_ERROR;
    update->Text(1, state);
    return update->Run();
  }

  Status WriteError(int rc, const std::string& what) const {
    const std::int64_t frames = stats_.frames;
    const int primary = rc & 0xFF;
    if (primary == SQLITE_FULL) {
      return UnavailableError(path_.string() + ": disk full (" + sqlite3_errstr(rc) + ") after " +
                              std::to_string(frames) + " frames");
    }
    return UnavailableError(path_.string() + ": write failed " + what + " (" + sqlite3_errmsg(db_.get()) +
                            ") after " + std::to_string(frames) + " frames");
  }

 private:
  void StopThread() {
    {
      std::lock_guard lock(mutex_);
      stopped_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  void Loop() {
    const auto interval = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(options_.commit_interval_s));
    auto next = std::chrono::steady_clock::now() + interval;
    while (true) {
      Batch batch;
      bool stop = false;
      {
        std::unique_lock lock(mutex_);
        wake_.wait_until(lock, next, [&] { return stopped_; });
        stop = stopped_;
        std::swap(batch, pending_);
      }
      next = std::chrono::steady_clock::now() + interval;
      if (!batch.empty() && !failed_) Commit(batch);
      if (stop) return;
    }
  }

  // One batch in one transaction, then a checkpoint. On error: rolled back, the error kept, writing stops.
  void Commit(const Batch& batch) {
    const auto start = std::chrono::steady_clock::now();
    Stats added;
    std::string what;
    const int rc = [&]() -> int {
      if (Exec(db_.get(), "BEGIN IMMEDIATE") != SQLITE_OK) return sqlite3_extended_errcode(db_.get());
      for (const LiveBodyFrame& f : batch.frames) {
        if (f.frame.device_index < 0 || f.frame.device_index >= num_devices_) {
          what = "(frame of device " + std::to_string(f.frame.device_index) + ", the session has " +
                 std::to_string(num_devices_) + ")";
          return SQLITE_MISUSE;
        }
        insert_frame_.Int(1, f.frame.device_index);
        insert_frame_.Int(2, f.sequence);
        insert_frame_.Int(3, f.frame.device_timestamp.count());
        insert_frame_.Int(4, f.host_timestamp_us);
        insert_frame_.Int(5, f.tracker_latency_us);
        insert_frame_.Int(6, static_cast<std::int64_t>(f.frame.bodies.size()));
        insert_frame_.Blob(7, internal::EncodeBodiesBlob(f.frame.bodies));
        if (const int r = insert_frame_.Run(); r != SQLITE_DONE) return r;
        ++added.frames;
      }
      // IMU: one row per device per batch, the samples in the order given.
      std::map<int, std::vector<LiveImuSample>> imu;
      for (const LiveImuSample& s : batch.imu) {
        if (s.device_index < 0 || s.device_index >= num_devices_) {
          what = "(IMU sample of device " + std::to_string(s.device_index) + ")";
          return SQLITE_MISUSE;
        }
        imu[s.device_index].push_back(s);
      }
      for (const auto& [device, samples] : imu) {
        insert_imu_.Int(1, device);
        insert_imu_.Int(2, samples.front().acc_timestamp_us);
        insert_imu_.Int(3, static_cast<std::int64_t>(samples.size()));
        insert_imu_.Blob(4, internal::EncodeImuBlob(samples));
        if (const int r = insert_imu_.Run(); r != SQLITE_DONE) return r;
        added.imu_samples += static_cast<std::int64_t>(samples.size());
      }
      for (const RigEvent& e : batch.events) {
        insert_event_.Int(1, e.host_timestamp_us);
        insert_event_.Int(2, e.device_index);
        insert_event_.Text(3, EventKindName(e.kind));
        insert_event_.Int(4, e.count);
        insert_event_.Text(5, e.text);
        if (const int r = insert_event_.Run(); r != SQLITE_DONE) return r;
        ++added.events;
      }
      for (const SessionSet& s : batch.sets) {
        insert_set_.Int(1, s.set_index);
        insert_set_.Int(2, s.timestamp_us);
        insert_set_.Int(3, s.max_residual_us);
        insert_set_.Int(4, s.host_timestamp_us);
        insert_set_.Text(5, s.decision);
        insert_set_.Blob(6, internal::EncodeSequenceBlob(s.sequence));
        if (const int r = insert_set_.Run(); r != SQLITE_DONE) return r;
        ++added.sets;
      }
      for (const auto& [set_index, frame] : batch.fused) {
        insert_fused_.Int(1, set_index);
        insert_fused_.Int(2, frame.timestamp.count());
        insert_fused_.Int(3, frame.devices_present);
        insert_fused_.Int(4, static_cast<std::int64_t>(frame.bodies.size()));
        insert_fused_.Blob(5, internal::EncodeFusedBodiesBlob(frame.bodies));
        if (const int r = insert_fused_.Run(); r != SQLITE_DONE) return r;
        ++added.fused;
      }
      if (batch.rig) {
        insert_rig_.Text(1, RigCalibrationToJson(*batch.rig));
        if (const int r = insert_rig_.Run(); r != SQLITE_DONE) return r;
      }
      if (Exec(db_.get(), "COMMIT") != SQLITE_OK) return sqlite3_extended_errcode(db_.get());
      return SQLITE_DONE;
    }();
    if (rc != SQLITE_DONE) {
      const Status error = rc == SQLITE_MISUSE && !what.empty()
                               ? InvalidArgumentError(path_.string() + ": not written: " + what + " after " +
                                                      std::to_string(stats().frames) + " frames")
                               : WriteError(rc, "committing a batch");
      if (!sqlite3_get_autocommit(db_.get())) Exec(db_.get(), "ROLLBACK");
      std::lock_guard lock(mutex_);
      failed_ = true;
      status_ = error;
      return;
    }
    // The main file holds every committed batch (what an immutable reader sees).
    sqlite3_wal_checkpoint_v2(db_.get(), nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const std::int64_t bytes = DatabaseBytes();
    std::lock_guard lock(mutex_);
    stats_.frames += added.frames;
    stats_.imu_samples += added.imu_samples;
    stats_.events += added.events;
    stats_.sets += added.sets;
    stats_.fused += added.fused;
    ++stats_.commits;
    stats_.bytes = bytes;
    stats_.last_commit_ms = ms;
  }

 public:
  std::int64_t DatabaseBytes() {
    std::int64_t pages = 0, page_size = 0;
    if (StatusOr<Statement> s = Statement::Prepare(db_.get(), "PRAGMA page_count"); s.ok()) {
      if (sqlite3_step(s->get()) == SQLITE_ROW) pages = s->ColInt(0);
    }
    if (StatusOr<Statement> s = Statement::Prepare(db_.get(), "PRAGMA page_size"); s.ok()) {
      if (sqlite3_step(s->get()) == SQLITE_ROW) page_size = s->ColInt(0);
    }
    return pages * page_size;
  }
  void CountInitialCommit() {
    std::lock_guard lock(mutex_);
    stats_.commits = 1;
    stats_.bytes = DatabaseBytes();
  }

 private:
  const fs::path path_;
  Db db_;
  const int num_devices_;
  const SessionWriterOptions options_;
  Statement insert_frame_, insert_imu_, insert_event_, insert_set_, insert_fused_, insert_rig_;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  Batch pending_;
  bool stopped_ = false;
  bool failed_ = false;
  Status status_;
  Stats stats_;
  std::thread thread_;
  bool finished_ = false;  // Finish's caller's thread only
};

SessionWriter::SessionWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

SessionWriter::~SessionWriter() {
  if (impl_) (void)impl_->Finish("stopped: not finished");
}

namespace {

Status CheckSessionDevices(const fs::path& path, const std::vector<DeviceInfo>& devices) {
  if (devices.empty()) return InvalidArgumentError(path.string() + ": a session needs at least one device");
  if (devices.size() > static_cast<std::size_t>(kMaxDevices)) {
    return InvalidArgumentError(path.string() + ": " + std::to_string(devices.size()) + " devices, at most " +
                                std::to_string(kMaxDevices));
  }
  std::set<std::string> serials;
  for (std::size_t d = 0; d < devices.size(); ++d) {
    if (devices[d].serial.empty()) {
      return InvalidArgumentError(path.string() + ": device " + std::to_string(d) + " has no serial");
    }
    if (!serials.insert(devices[d].serial).second) {
      return InvalidArgumentError(path.string() + ": device serial '" + devices[d].serial + "' given twice");
    }
    if (d > 0 && devices[d].role == DeviceRole::kMaster) {
      return InvalidArgumentError(path.string() + ": device " + std::to_string(d) + " (" + devices[d].serial +
                                  ") is MASTER; the master is device 0");
    }
    if (devices[d].calibration && devices[d].calibration->serial.size() > kMaxSerialBytes) {
      return InvalidArgumentError(path.string() + ": device " + std::to_string(d) +
                                  ": factory calibration serial too long");
    }
  }
  return Status::Ok();
}

// Schema, header and devices in the first transaction.
Status InitializeSession(sqlite3* db,
                         const fs::path& path,
                         const SessionHeader& header,
                         const std::vector<DeviceInfo>& devices,
                         const SessionWriterOptions& options) {
  const auto fail = [&](const std::string& what) {
    return UnavailableError(path.string() + ": cannot create the session (" + what + ": " +
                            sqlite3_errmsg(db) + ")");
  };
  if (Exec(db, "PRAGMA journal_mode=WAL") != SQLITE_OK) return fail("journal_mode=WAL");
  if (Exec(db, "PRAGMA synchronous=NORMAL") != SQLITE_OK) return fail("synchronous=NORMAL");
  if (options.max_bytes > 0) {
    const std::string pragma =
        "PRAGMA max_page_count=" + std::to_string(std::max<std::int64_t>(options.max_bytes / 4096, 16));
    if (Exec(db, "PRAGMA page_size=4096") != SQLITE_OK || Exec(db, pragma.c_str()) != SQLITE_OK) {
      return fail("max_page_count");
    }
  }
  if (Exec(db, "BEGIN IMMEDIATE") != SQLITE_OK) return fail("begin");
  if (Exec(db, kSchema) != SQLITE_OK) return fail("schema");
  const std::string version = "PRAGMA user_version=" + std::to_string(kSessionSchemaVersion);
  if (Exec(db, version.c_str()) != SQLITE_OK) return fail("user_version");

  KINMOCAP_ASSIGN_OR_RETURN(Statement meta,
                            Statement::Prepare(db, "INSERT INTO meta(key, value) VALUES (?, ?)"));
  std::string options_json = header.options_json.empty() ? "{}" : header.options_json;
  const std::vector<std::pair<std::string, std::string>> rows = {
      {"format", std::string(kFormatName)},
      {"schema_version", std::to_string(kSessionSchemaVersion)},
      {"kinmocap_version", header.kinmocap_version},
      {"created_utc", header.created_utc},
      {"command_line", header.command_line},
      {"source", header.source},
      {"options_json", options_json},
      {"state", "capturing"},
  };
  for (const auto& [key, value] : rows) {
    meta.Text(1, key);
    meta.Text(2, value);
    if (meta.Run() != SQLITE_DONE) return fail("meta");
  }
  KINMOCAP_ASSIGN_OR_RETURN(
      Statement device,
      Statement::Prepare(db,
                         "INSERT INTO devices(device_index, serial, role, "
                         "subordinate_delay_off_master_us, depth_delay_off_color_us, "
                         "depth_mode, color_resolution, fps, source, notes_json, "
                         "factory_calibration) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  for (std::size_t d = 0; d < devices.size(); ++d) {
    const DeviceInfo& info = devices[d];
    std::string notes;
    try {
      notes = nlohmann::json(info.notes).dump();
    } catch (const nlohmann::json::exception& e) {
      return InvalidArgumentError(path.string() + ": device " + info.serial +
                                  ": notes must be UTF-8: " + e.what());
    }
    device.Int(1, static_cast<std::int64_t>(d));
    device.Text(2, info.serial);
    device.Text(3, DeviceRoleName(info.role));
    device.Int(4, info.subordinate_delay_off_master_us);
    device.Int(5, info.depth_delay_off_color_us);
    device.Text(6, DepthModeName(info.depth_mode));
    device.Text(7, ColorResolutionName(info.color_resolution));
    device.Real(8, info.fps);
    device.Text(9, info.source);
    device.Text(10, notes);
    if (info.calibration) {
      device.Blob(11, internal::EncodeFactoryCalibrationBlob(*info.calibration));
    } else {
      device.Null(11);
    }
    if (device.Run() != SQLITE_DONE) return fail("devices");
  }
  if (Exec(db, "COMMIT") != SQLITE_OK) return fail("commit");
  sqlite3_wal_checkpoint_v2(db, nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<SessionWriter>> SessionWriter::Create(const fs::path& path,
                                                               const SessionHeader& header,
                                                               const std::vector<DeviceInfo>& devices,
                                                               const SessionWriterOptions& options) {
  options.Check();
  KINMOCAP_RETURN_IF_ERROR(CheckSessionDevices(path, devices));
  // Created exclusively: an existing session (or any file) is never overwritten.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int error = errno;
    if (error == EEXIST) {
      return FailedPreconditionError(
          path.string() + ": exists already; a session is never overwritten (choose another path)");
    }
    return UnavailableError(path.string() + ": cannot create (" + std::strerror(error) + ")");
  }
  ::close(fd);
  const auto remove_created = [&] {
    std::error_code ignored;
    fs::remove(path, ignored);
    fs::remove(SideFile(path, "-wal"), ignored);
    fs::remove(SideFile(path, "-shm"), ignored);
  };
  StatusOr<Db> db = OpenDb(path.string(), SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX, path);
  if (!db.ok()) {
    remove_created();
    return db.status();
  }
  sqlite3* raw = db->get();
  if (Status init = InitializeSession(raw, path, header, devices, options); !init.ok()) {
    db->reset();
    remove_created();
    return init;
  }
  auto impl = std::make_unique<Impl>(path, std::move(db).value(), static_cast<int>(devices.size()), options);
  if (Status prepared = impl->Prepare(); !prepared.ok()) {
    impl.reset();
    remove_created();
    return prepared;
  }
  impl->CountInitialCommit();
  impl->Start();
  return std::unique_ptr<SessionWriter>(new SessionWriter(std::move(impl)));
}

void SessionWriter::AddFrame(const LiveBodyFrame& frame) {
  impl_->Append([&](Impl::Batch& b) { b.frames.push_back(frame); });
}
void SessionWriter::AddImu(const LiveImuSample& sample) {
  impl_->Append([&](Impl::Batch& b) { b.imu.push_back(sample); });
}
void SessionWriter::AddEvent(const RigEvent& event) {
  impl_->Append([&](Impl::Batch& b) { b.events.push_back(event); });
}
void SessionWriter::AddSet(const SessionSet& set) {
  impl_->Append([&](Impl::Batch& b) { b.sets.push_back(set); });
}
void SessionWriter::AddFused(std::int64_t set_index, const FusedFrame& frame) {
  impl_->Append([&](Impl::Batch& b) { b.fused.emplace_back(set_index, frame); });
}
void SessionWriter::SetRigCalibration(const RigCalibration& rig) {
  impl_->Append([&](Impl::Batch& b) { b.rig = rig; });
}
Status SessionWriter::status() const { return impl_->status(); }
SessionWriter::Stats SessionWriter::stats() const { return impl_->stats(); }
Status SessionWriter::Finish(std::string_view state) { return impl_->Finish(state); }

// ============================================================================= reader.
namespace {

// A private copy of a session whose writer left a -wal file (killed), removed with the last user.
class RecoveredCopy {
 public:
  ~RecoveredCopy() {
    std::error_code ignored;
    if (!dir_.empty()) fs::remove_all(dir_, ignored);
  }
  static StatusOr<std::shared_ptr<RecoveredCopy>> Make(const fs::path& path) {
    auto copy = std::make_shared<RecoveredCopy>();
    std::string pattern = (fs::temp_directory_path() / "kinmocap-session-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) {
      return UnavailableError(path.string() + ": cannot make a temporary folder to recover the session in (" +
                              std::strerror(errno) + ")");
    }
    copy->dir_ = pattern;
    copy->file_ = copy->dir_ / "session.kmsession";
    std::error_code error;
    fs::copy_file(path, copy->file_, error);
    if (!error) fs::copy_file(SideFile(path, "-wal"), SideFile(copy->file_, "-wal"), error);
    if (error) {
      return UnavailableError(path.string() + ": cannot copy the unfinished session to " +
                              copy->dir_.string() + " (" + error.message() + ")");
    }
    return copy;
  }
  const fs::path& file() const { return file_; }

 private:
  fs::path dir_, file_;
};

// How a reader (and each source it opens) reaches the database.
struct SessionLocation {
  fs::path path;                        // the session, for messages
  std::shared_ptr<RecoveredCopy> copy;  // set: read the copy (read-write open; the copy is private)
  StatusOr<Db> Open() const {
    if (copy) {
      return OpenDb(FileUri(copy->file(), "mode=rw"), SQLITE_OPEN_READWRITE | SQLITE_OPEN_URI, path);
    }
    return OpenDb(FileUri(path, "mode=ro&immutable=1"), SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, path);
  }
};

Status CorruptError(const fs::path& path,
                    const std::string& table,
                    std::int64_t row,
                    const std::string& column,
                    const Status& what) {
  return DataLossError(path.string() + ": table " + table + ", row " + std::to_string(row) + ", column " +
                       column + ": " + what.message() + ": file is corrupt");
}

Status QueryError(const fs::path& path, sqlite3* db, const std::string& what) {
  return DataLossError(path.string() + ": reading " + what + " failed (" + sqlite3_errmsg(db) +
                       "): not a readable kinmocap session");
}

// Runs `sql`, calling row(stmt) for every row; errors name the path and `what`.
template <typename RowFn>
Status ForEachRow(sqlite3* db,
                  const fs::path& path,
                  const std::string& what,
                  const char* sql,
                  RowFn&& row,
                  const std::function<void(Statement&)>& bind = {}) {
  StatusOr<Statement> s = Statement::Prepare(db, sql);
  if (!s.ok()) return QueryError(path, db, what);
  if (bind) bind(*s);
  while (true) {
    const int rc = sqlite3_step(s->get());
    if (rc == SQLITE_DONE) return Status::Ok();
    if (rc != SQLITE_ROW) return QueryError(path, db, what);
    KINMOCAP_RETURN_IF_ERROR(row(*s));
  }
}

// One device's frames, read row by row from its own connection.
class SessionDeviceSource final : public BodyFrameSource {
 public:
  static StatusOr<std::unique_ptr<BodyFrameSource>> Open(const SessionLocation& location,
                                                         int device_index,
                                                         DeviceInfo info,
                                                         std::int64_t frames) {
    std::unique_ptr<SessionDeviceSource> source(new SessionDeviceSource());
    source->location_ = location;
    source->device_index_ = device_index;
    source->info_ = std::move(info);
    source->frames_ = frames;
    KINMOCAP_ASSIGN_OR_RETURN(source->db_, location.Open());
    StatusOr<Statement> s = Statement::Prepare(source->db_.get(), kFramesQuery);
    if (!s.ok()) return QueryError(location.path, source->db_.get(), "the frames");
    source->query_ = std::move(s).value();
    source->query_.Int(1, device_index);
    return std::unique_ptr<BodyFrameSource>(std::move(source));
  }
  const DeviceInfo& info() const override { return info_; }
  StatusOr<bool> Next(BodyFrame* frame) override {
    const int rc = sqlite3_step(query_.get());
    if (rc == SQLITE_DONE) return false;
    if (rc != SQLITE_ROW)
      return QueryError(location_.path, db_.get(), "the frames of device " + info_.serial);
    frame->device_index = 0;
    frame->device_timestamp = std::chrono::microseconds(query_.ColInt(2));
    if (Status s = internal::DecodeBodiesBlob(query_.ColBlob(6), &frame->bodies); !s.ok()) {
      return CorruptError(location_.path, "frames", query_.ColInt(0), "bodies", s);
    }
    return true;
  }
  Status Rewind() override {
    sqlite3_reset(query_.get());
    return Status::Ok();
  }
  std::optional<std::size_t> SizeHint() const override { return static_cast<std::size_t>(frames_); }

 private:
  SessionDeviceSource() = default;
  SessionLocation location_;
  int device_index_ = 0;
  DeviceInfo info_;
  std::int64_t frames_ = 0;
  Db db_;
  Statement query_;
};

}  // namespace

class SessionReader::Impl {
 public:
  SessionLocation location;
  Db db;
  SessionHeader header;
  std::string state;
  std::vector<DeviceInfo> devices;
  std::optional<RigCalibration> rig;
  Counts counts;

  const fs::path& path() const { return location.path; }

  Status Load() {
    sqlite3* d = db.get();
    const fs::path& p = path();
    // Is it a session at all?
    std::map<std::string, std::string> meta;
    {
      StatusOr<Statement> s = Statement::Prepare(d, "SELECT key, value FROM meta");
      if (!s.ok()) {
        return InvalidArgumentError(p.string() + ": not a kinmocap session (" + sqlite3_errmsg(d) + ")");
      }
      while (true) {
        const int rc = sqlite3_step(s->get());
        if (rc == SQLITE_DONE) break;
        if (rc != SQLITE_ROW) return QueryError(p, d, "the meta table");
        meta[s->ColText(0)] = s->ColText(1);
      }
    }
    if (meta["format"] != kFormatName) {
      return InvalidArgumentError(p.string() + ": not a kinmocap session (meta 'format' is '" +
                                  meta["format"] + "', expected '" + std::string(kFormatName) + "')");
    }
    std::int64_t user_version = 0;
    if (StatusOr<Statement> s = Statement::Prepare(d, "PRAGMA user_version"); s.ok()) {
      if (sqlite3_step(s->get()) == SQLITE_ROW) user_version = s->ColInt(0);
    }
    const std::string schema = meta["schema_version"];
    if (user_version > kSessionSchemaVersion || schema != std::to_string(user_version)) {
      if (user_version > kSessionSchemaVersion) {
        return UnimplementedError(p.string() + ": session schema version " + std::to_string(user_version) +
                                  " is newer than this build reads (" +
                                  std::to_string(kSessionSchemaVersion) + "); update kinmocap");
      }
      return DataLossError(p.string() + ": schema version " + std::to_string(user_version) +
                           " disagrees with meta 'schema_version' '" + schema + "': file is corrupt");
    }
    if (user_version < 1) {
      return DataLossError(p.string() + ": schema version " + std::to_string(user_version) +
                           ": file is corrupt");
    }
    header.kinmocap_version = meta["kinmocap_version"];
    header.created_utc = meta["created_utc"];
    header.command_line = meta["command_line"];
    header.source = meta["source"];
    header.options_json = meta["options_json"];
    state = meta["state"];

    KINMOCAP_RETURN_IF_ERROR(LoadDevices());
    KINMOCAP_RETURN_IF_ERROR(ForEachRow(
        d, p, "the rig calibration", "SELECT json FROM rig_calibration", [&](Statement& s) -> Status {
          StatusOr<RigCalibration> parsed =
              ParseRigCalibrationJson(s.ColText(0), p.string() + ": table rig_calibration");
          if (!parsed.ok()) return parsed.status();
          rig = std::move(parsed).value();
          return Status::Ok();
        }));
    return LoadCounts();
  }

  Status LoadDevices() {
    const fs::path& p = path();
    return ForEachRow(
        db.get(),
        p,
        "the devices",
        "SELECT device_index, serial, role, subordinate_delay_off_master_us, depth_delay_off_color_us, "
        "depth_mode, color_resolution, fps, source, notes_json, factory_calibration FROM devices "
        "ORDER BY device_index",
        [&](Statement& s) -> Status {
          const std::int64_t index = s.ColInt(0);
          const auto bad = [&](const std::string& column, const std::string& what) {
            return CorruptError(p, "devices", index, column, DataLossError(what));
          };
          if (index != static_cast<std::int64_t>(devices.size())) {
            return bad("device_index", "expected " + std::to_string(devices.size()));
          }
          DeviceInfo& info = devices.emplace_back();
          info.serial = s.ColText(1);
          const std::string role = s.ColText(2);
          const std::optional<DeviceRole> r = DeviceRoleFromName(role);
          if (!r) return bad("role", "unknown role '" + role + "'");
          info.role = *r;
          info.subordinate_delay_off_master_us = s.ColInt(3);
          info.depth_delay_off_color_us = s.ColInt(4);
          const std::string depth = s.ColText(5);
          const std::optional<DepthMode> mode = DepthModeFromName(depth);
          if (!mode) return bad("depth_mode", "unknown depth mode '" + depth + "'");
          info.depth_mode = *mode;
          const std::string color = s.ColText(6);
          const std::optional<ColorResolution> resolution = ColorResolutionFromName(color);
          if (!resolution) return bad("color_resolution", "unknown colour resolution '" + color + "'");
          info.color_resolution = *resolution;
          info.fps = s.ColReal(7);
          info.source = s.ColText(8);
          try {
            const nlohmann::json notes = nlohmann::json::parse(s.ColText(9));
            if (!notes.is_array()) return bad("notes_json", "expected a JSON array of strings");
            for (const auto& note : notes) {
              if (!note.is_string()) return bad("notes_json", "expected a JSON array of strings");
              info.notes.push_back(note.get<std::string>());
            }
          } catch (const nlohmann::json::exception& e) {
            return bad("notes_json", e.what());
          }
          if (!s.ColIsNull(10)) {
            StatusOr<FactoryCalibration> calibration = internal::DecodeFactoryCalibrationBlob(s.ColBlob(10));
            if (!calibration.ok()) {
              return CorruptError(p, "devices", index, "factory_calibration", calibration.status());
            }
            info.calibration = std::move(calibration).value();
          }
          return Status::Ok();
        });
  }

  Status LoadCounts() {
    sqlite3* d = db.get();
    const fs::path& p = path();
    counts.frames_per_device.assign(devices.size(), 0);
    counts.timestamp_range_us.assign(devices.size(), {0, 0});
    counts.host_range_us.assign(devices.size(), {0, 0});
    KINMOCAP_RETURN_IF_ERROR(ForEachRow(
        d,
        p,
        "the frames",
        "SELECT device_index, COUNT(*), MIN(device_timestamp_us), MAX(device_timestamp_us), "
        "MIN(host_timestamp_us), MAX(host_timestamp_us) FROM frames GROUP BY device_index",
        [&](Statement& s) -> Status {
          const std::int64_t device = s.ColInt(0);
          if (device < 0 || device >= static_cast<std::int64_t>(devices.size())) {
            return DataLossError(p.string() + ": table frames: device_index " + std::to_string(device) +
                                 " is not a device of the session: file is corrupt");
          }
          counts.frames_per_device[device] = s.ColInt(1);
          counts.timestamp_range_us[device] = {s.ColInt(2), s.ColInt(3)};
          counts.host_range_us[device] = {s.ColInt(4), s.ColInt(5)};
          counts.frames += s.ColInt(1);
          return Status::Ok();
        }));
    const auto count = [&](const char* sql, const char* what, std::int64_t* out) {
      return ForEachRow(d, p, what, sql, [&](Statement& s) -> Status {
        *out = s.ColInt(0);
        return Status::Ok();
      });
    };
    KINMOCAP_RETURN_IF_ERROR(
        count("SELECT COALESCE(SUM(sample_count), 0) FROM imu", "the IMU samples", &counts.imu_samples));
    KINMOCAP_RETURN_IF_ERROR(count("SELECT COUNT(*) FROM events", "the events", &counts.events));
    KINMOCAP_RETURN_IF_ERROR(count("SELECT COUNT(*) FROM sets", "the sets", &counts.sets));
    return count("SELECT COUNT(*) FROM fused", "the fused frames", &counts.fused);
  }

  Status CheckDevice(int device_index) const {
    if (device_index < 0 || device_index >= static_cast<int>(devices.size())) {
      return InvalidArgumentError(path().string() + ": no device " + std::to_string(device_index) +
                                  " (the session has " + std::to_string(devices.size()) + ")");
    }
    return Status::Ok();
  }
};

SessionReader::SessionReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SessionReader::~SessionReader() = default;

StatusOr<std::unique_ptr<SessionReader>> SessionReader::Open(const fs::path& path) {
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    return NotFoundError(path.string() + ": no such session file");
  }
  auto impl = std::make_unique<Impl>();
  impl->location.path = path;
  if (fs::file_size(SideFile(path, "-wal"), error) > 0 && !error) {
    // The writer was killed: its last batches may be in the WAL only (or half-way through a checkpoint).
    KINMOCAP_ASSIGN_OR_RETURN(impl->location.copy, RecoveredCopy::Make(path));
  }
  KINMOCAP_ASSIGN_OR_RETURN(impl->db, impl->location.Open());
  KINMOCAP_RETURN_IF_ERROR(impl->Load());
  return std::unique_ptr<SessionReader>(new SessionReader(std::move(impl)));
}

const fs::path& SessionReader::path() const { return impl_->path(); }
const SessionHeader& SessionReader::header() const { return impl_->header; }
const std::string& SessionReader::state() const { return impl_->state; }
const std::vector<DeviceInfo>& SessionReader::devices() const { return impl_->devices; }
const std::optional<RigCalibration>& SessionReader::rig_calibration() const { return impl_->rig; }
bool SessionReader::recovered() const { return impl_->location.copy != nullptr; }
SessionReader::Counts SessionReader::counts() const { return impl_->counts; }

StatusOr<std::unique_ptr<BodyFrameSource>> SessionReader::OpenDevice(int device_index) const {
  KINMOCAP_RETURN_IF_ERROR(impl_->CheckDevice(device_index));
  DeviceInfo info = impl_->devices[device_index];
  info.source = path().string() + "#" + info.serial;
  return SessionDeviceSource::Open(
      impl_->location, device_index, std::move(info), impl_->counts.frames_per_device[device_index]);
}

StatusOr<std::vector<LiveBodyFrame>> SessionReader::ReadFrames(int device_index) const {
  KINMOCAP_RETURN_IF_ERROR(impl_->CheckDevice(device_index));
  std::vector<LiveBodyFrame> frames;
  frames.reserve(static_cast<std::size_t>(impl_->counts.frames_per_device[device_index]));
  KINMOCAP_RETURN_IF_ERROR(ForEachRow(
      impl_->db.get(),
      path(),
      "the frames",
      kFramesQuery,
      [&](Statement& s) -> Status {
        LiveBodyFrame& f = frames.emplace_back();
        f.frame.device_index = device_index;
        f.sequence = s.ColInt(1);
        f.frame.device_timestamp = std::chrono::microseconds(s.ColInt(2));
        f.host_timestamp_us = s.ColInt(3);
        f.tracker_latency_us = s.ColInt(4);
        if (Status d = internal::DecodeBodiesBlob(s.ColBlob(6), &f.frame.bodies); !d.ok()) {
          return CorruptError(path(), "frames", s.ColInt(0), "bodies", d);
        }
        if (static_cast<std::int64_t>(f.frame.bodies.size()) != s.ColInt(5)) {
          return CorruptError(path(),
                              "frames",
                              s.ColInt(0),
                              "body_count",
                              DataLossError(std::to_string(s.ColInt(5)) + " but the blob holds " +
                                            std::to_string(f.frame.bodies.size()) + " bodies"));
        }
        return Status::Ok();
      },
      [&](Statement& s) { s.Int(1, device_index); }));
  return frames;
}

StatusOr<std::vector<LiveImuSample>> SessionReader::ReadImu(int device_index) const {
  KINMOCAP_RETURN_IF_ERROR(impl_->CheckDevice(device_index));
  std::vector<LiveImuSample> samples;
  KINMOCAP_RETURN_IF_ERROR(ForEachRow(
      impl_->db.get(),
      path(),
      "the IMU samples",
      "SELECT rowid, sample_count, samples FROM imu WHERE device_index = ? ORDER BY rowid",
      [&](Statement& s) -> Status {
        const std::size_t before = samples.size();
        if (Status d = internal::DecodeImuBlob(s.ColBlob(2), device_index, &samples); !d.ok()) {
          return CorruptError(path(), "imu", s.ColInt(0), "samples", d);
        }
        if (static_cast<std::int64_t>(samples.size() - before) != s.ColInt(1)) {
          return CorruptError(path(),
                              "imu",
                              s.ColInt(0),
                              "sample_count",
                              DataLossError(std::to_string(s.ColInt(1)) + " but the blob holds " +
                                            std::to_string(samples.size() - before)));
        }
        return Status::Ok();
      },
      [&](Statement& s) { s.Int(1, device_index); }));
  return samples;
}

StatusOr<std::vector<RigEvent>> SessionReader::ReadEvents() const {
  std::vector<RigEvent> events;
  KINMOCAP_RETURN_IF_ERROR(
      ForEachRow(impl_->db.get(),
                 path(),
                 "the events",
                 "SELECT event_index, host_timestamp_us, device_index, kind, count, text FROM events ORDER "
                 "BY event_index",
                 [&](Statement& s) -> Status {
                   RigEvent& e = events.emplace_back();
                   e.host_timestamp_us = s.ColInt(1);
                   e.device_index = static_cast<int>(s.ColInt(2));
                   const std::string kind = s.ColText(3);
                   const std::optional<RigEventKind> k = EventKindFromName(kind);
                   if (!k) {
                     return CorruptError(
                         path(), "events", s.ColInt(0), "kind", DataLossError("unknown kind '" + kind + "'"));
                   }
                   e.kind = *k;
                   e.count = s.ColInt(4);
                   e.text = s.ColText(5);
                   return Status::Ok();
                 }));
  return events;
}

StatusOr<std::vector<SessionSet>> SessionReader::ReadSets() const {
  std::vector<SessionSet> sets;
  KINMOCAP_RETURN_IF_ERROR(ForEachRow(
      impl_->db.get(),
      path(),
      "the sets",
      "SELECT set_index, timestamp_us, max_residual_us, host_timestamp_us, decision, sequence FROM sets "
      "ORDER BY set_index",
      [&](Statement& s) -> Status {
        SessionSet& set = sets.emplace_back();
        set.set_index = s.ColInt(0);
        set.timestamp_us = s.ColInt(1);
        set.max_residual_us = s.ColInt(2);
        set.host_timestamp_us = s.ColInt(3);
        set.decision = s.ColText(4);
        if (Status d = internal::DecodeSequenceBlob(s.ColBlob(5), &set.sequence); !d.ok()) {
          return CorruptError(path(), "sets", set.set_index, "sequence", d);
        }
        return Status::Ok();
      }));
  return sets;
}

StatusOr<std::vector<std::pair<std::int64_t, FusedFrame>>> SessionReader::ReadFused() const {
  std::vector<std::pair<std::int64_t, FusedFrame>> fused;
  KINMOCAP_RETURN_IF_ERROR(ForEachRow(
      impl_->db.get(),
      path(),
      "the fused frames",
      "SELECT set_index, timestamp_us, devices_present, body_count, bodies FROM fused ORDER BY set_index",
      [&](Statement& s) -> Status {
        auto& [set_index, frame] = fused.emplace_back();
        set_index = s.ColInt(0);
        frame.timestamp = std::chrono::microseconds(s.ColInt(1));
        frame.devices_present = static_cast<std::uint32_t>(s.ColInt(2));
        if (Status d = internal::DecodeFusedBodiesBlob(s.ColBlob(4), &frame.bodies); !d.ok()) {
          return CorruptError(path(), "fused", set_index, "bodies", d);
        }
        if (static_cast<std::int64_t>(frame.bodies.size()) != s.ColInt(3)) {
          return CorruptError(path(),
                              "fused",
                              set_index,
                              "body_count",
                              DataLossError(std::to_string(s.ColInt(3)) + " but the blob holds " +
                                            std::to_string(frame.bodies.size()) + " bodies"));
        }
        return Status::Ok();
      }));
  return fused;
}

}  // namespace kinmocap
