// File: frame_source.h
// -----------------------------------------------------------------------------
// BodyFrameSource: one device's body frames, read forward one at a time. Every
// source of kinmocap gives this interface — a .kmbs file read frame by frame
// (io/body_stream.h BodyStreamReader), an import or simulation held in memory
// (DeviceStreamSource below), and later a live device or a network node — so
// the pipeline's stages (pipeline/fuse_stages.h) never know where frames come
// from and never hold a whole take.
//
// Offline takes are read twice: once for the timeline (timestamps, clock
// offsets, synchronization), then frame by frame for fusion; Rewind() starts
// the second pass. A live source cannot rewind and says so.
//
// Example:
//   BodyFrame frame;
//   while (true) {
//     KINMOCAP_ASSIGN_OR_RETURN(const bool more, source.Next(&frame));
//     if (!more) break;
//     Use(frame);
//   }
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <cstddef>
#include <optional>
#include <utility>

namespace kinmocap {

class BodyFrameSource {
 public:
  virtual ~BodyFrameSource() = default;
  // The device's metadata (serial, role, delays, fps, modes, factory calibration).
  virtual const DeviceInfo& info() const = 0;
  // Reads the next frame into *frame (device_index 0; the session assigns it). false at the end of
  // the stream; an error names the source and the position in it.
  virtual StatusOr<bool> Next(BodyFrame* frame) = 0;
  // Back to before the first frame.
  virtual Status Rewind() = 0;
  // How many frames the source holds, when it knows (for reserving); may count frames the source
  // will skip.
  virtual std::optional<std::size_t> SizeHint() const { return std::nullopt; }
};

// The frames of a DeviceStream in memory: borrowed (the stream must outlive the source) or owned.
class DeviceStreamSource final : public BodyFrameSource {
 public:
  explicit DeviceStreamSource(const DeviceStream* borrowed) : stream_(borrowed) {}
  explicit DeviceStreamSource(DeviceStream owned) : owned_(std::move(owned)), stream_(&owned_) {}
  DeviceStreamSource(const DeviceStreamSource&) = delete;
  DeviceStreamSource& operator=(const DeviceStreamSource&) = delete;

  const DeviceInfo& info() const override { return stream_->info; }
  StatusOr<bool> Next(BodyFrame* frame) override {
    if (next_ >= stream_->frames.size()) return false;
    *frame = stream_->frames[next_++];
    return true;
  }
  Status Rewind() override {
    next_ = 0;
    return Status::Ok();
  }
  std::optional<std::size_t> SizeHint() const override { return stream_->frames.size(); }
  const DeviceStream& stream() const { return *stream_; }

 private:
  DeviceStream owned_;
  const DeviceStream* stream_;
  std::size_t next_ = 0;
};

}  // namespace kinmocap
