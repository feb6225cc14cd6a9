#include "kinmocap/io/bvh_reader.h"

#include "kinmocap/io/file_util.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

constexpr int kMaxJoints = 1000;
constexpr int kMaxDepth = 200;
constexpr long long kMaxValues = 200'000'000;  // frames x channels

struct Token {
  std::string_view text;
  int line = 0;
};

class BvhParser {
 public:
  BvhParser(std::string_view text, std::string_view name) : text_(text), name_(name) {
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") text_.remove_prefix(3);
  }

  StatusOr<BvhMotion> Parse() {
    KINMOCAP_RETURN_IF_ERROR(Expect("HIERARCHY"));
    KINMOCAP_ASSIGN_OR_RETURN(Token root, Next("ROOT"));
    if (root.text != "ROOT") return Error(root.line, "expected ROOT, got '" + std::string(root.text) + "'");
    KINMOCAP_RETURN_IF_ERROR(ParseJoint(-1, 0));
    KINMOCAP_ASSIGN_OR_RETURN(Token motion, Next("MOTION"));
    if (motion.text == "ROOT") return Error(motion.line, "more than one ROOT is not supported");
    if (motion.text != "MOTION")
      return Error(motion.line, "expected MOTION, got '" + std::string(motion.text) + "'");
    KINMOCAP_RETURN_IF_ERROR(Expect("Frames:"));
    KINMOCAP_ASSIGN_OR_RETURN(Token frames_token, Next("the frame count"));
    long long num_frames = 0;
    if (!ParseInteger(frames_token.text, &num_frames) || num_frames < 0) {
      return Error(frames_token.line,
                   "Frames: expected a non-negative integer, got '" + std::string(frames_token.text) + "'");
    }
    KINMOCAP_RETURN_IF_ERROR(Expect("Frame"));
    KINMOCAP_RETURN_IF_ERROR(Expect("Time:"));
    KINMOCAP_ASSIGN_OR_RETURN(Token time_token, Next("the frame time"));
    double frame_time = 0.0;
    if (!ParseDouble(time_token.text, &frame_time) || !(frame_time > 0.0)) {
      return Error(
          time_token.line,
          "Frame Time: expected a positive number of seconds, got '" + std::string(time_token.text) + "'");
    }
    motion_.frame_time_s = frame_time;
    motion_.num_channels = num_channels_;
    if (num_frames * std::max(num_channels_, 1) > kMaxValues) {
      return Error(frames_token.line, "Frames: " + std::to_string(num_frames) + " frames is too many");
    }
    KINMOCAP_RETURN_IF_ERROR(ParseFrames(num_frames, frames_token.line));
    return std::move(motion_);
  }

 private:
  Status Error(int line, const std::string& message) const {
    std::string prefix =
        name_.empty() ? "line " + std::to_string(line) : std::string(name_) + ":" + std::to_string(line);
    return InvalidArgumentError(prefix + ": " + message);
  }

  // The next whitespace-separated token; `what` names what was expected for the end-of-file error.
  StatusOr<Token> Next(std::string_view what) {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') {
        ++line_;
        ++pos_;
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos_;
      } else {
        break;
      }
    }
    if (pos_ >= text_.size()) return Error(line_, "unexpected end of file, expected " + std::string(what));
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
    return Token{text_.substr(start, pos_ - start), line_};
  }

  Status Expect(std::string_view keyword) {
    KINMOCAP_ASSIGN_OR_RETURN(Token token, Next(keyword));
    if (token.text != keyword) {
      return Error(token.line,
                   "expected " + std::string(keyword) + ", got '" + std::string(token.text) + "'");
    }
    return Status::Ok();
  }

  static bool IsSpace(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
  }

  static bool ParseDouble(std::string_view text, double* value) {
    if (!text.empty() && text.front() == '+') text.remove_prefix(1);
    if (text.empty()) return false;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), *value);
    return error == std::errc() && end == text.data() + text.size() && std::isfinite(*value);
  }

  static bool ParseInteger(std::string_view text, long long* value) {
    if (text.empty()) return false;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), *value);
    return error == std::errc() && end == text.data() + text.size();
  }

  StatusOr<Eigen::Vector3d> ParseOffset() {
    Eigen::Vector3d offset;
    for (int i = 0; i < 3; ++i) {
      KINMOCAP_ASSIGN_OR_RETURN(Token token, Next("an OFFSET value"));
      if (!ParseDouble(token.text, &offset[i])) {
        return Error(token.line, "OFFSET: expected a number, got '" + std::string(token.text) + "'");
      }
    }
    return offset;
  }

  Status ParseJoint(int parent, int depth) {
    if (depth > kMaxDepth) return Error(line_, "joint hierarchy nested too deeply");
    KINMOCAP_ASSIGN_OR_RETURN(Token name, Next("a joint name"));
    if (name.text == "{") return Error(name.line, "joint without a name");
    if (static_cast<int>(motion_.joints.size()) >= kMaxJoints) return Error(name.line, "too many joints");
    const int index = static_cast<int>(motion_.joints.size());
    {
      BvhJoint& joint = motion_.joints.emplace_back();
      joint.name = std::string(name.text);
      joint.parent = parent;
      joint.first_channel = num_channels_;
    }
    KINMOCAP_RETURN_IF_ERROR(Expect("{"));
    KINMOCAP_ASSIGN_OR_RETURN(Token offset_keyword, Next("OFFSET"));
    if (offset_keyword.text != "OFFSET") {
      return Error(offset_keyword.line, "expected OFFSET, got '" + std::string(offset_keyword.text) + "'");
    }
    KINMOCAP_ASSIGN_OR_RETURN(motion_.joints[index].offset, ParseOffset());
    bool has_channels = false;
    for (;;) {
      KINMOCAP_ASSIGN_OR_RETURN(Token token, Next("'}'"));
      if (token.text == "}") break;
      if (token.text == "CHANNELS") {
        if (has_channels)
          return Error(token.line, "joint '" + motion_.joints[index].name + "' has two CHANNELS lines");
        has_channels = true;
        KINMOCAP_ASSIGN_OR_RETURN(Token count_token, Next("the channel count"));
        long long count = 0;
        if (!ParseInteger(count_token.text, &count) || count < 0 || count > 6) {
          return Error(count_token.line,
                       "CHANNELS: expected a count 0..6, got '" + std::string(count_token.text) + "'");
        }
        for (long long c = 0; c < count; ++c) {
          KINMOCAP_ASSIGN_OR_RETURN(Token channel_token, Next("a channel name"));
          const std::optional<BvhChannel> channel = BvhChannelFromName(channel_token.text);
          if (!channel) {
            return Error(channel_token.line, "unknown channel '" + std::string(channel_token.text) + "'");
          }
          motion_.joints[index].channels.push_back(*channel);
        }
        motion_.joints[index].first_channel = num_channels_;
        num_channels_ += static_cast<int>(count);
      } else if (token.text == "JOINT") {
        KINMOCAP_RETURN_IF_ERROR(ParseJoint(index, depth + 1));
      } else if (token.text == "End") {
        KINMOCAP_RETURN_IF_ERROR(Expect("Site"));
        KINMOCAP_RETURN_IF_ERROR(Expect("{"));
        KINMOCAP_RETURN_IF_ERROR(Expect("OFFSET"));
        KINMOCAP_ASSIGN_OR_RETURN(Eigen::Vector3d end_offset, ParseOffset());
        KINMOCAP_RETURN_IF_ERROR(Expect("}"));
        if (!motion_.joints[index].end_site) motion_.joints[index].end_site = end_offset;
      } else {
        return Error(token.line,
                     "expected CHANNELS, JOINT, End Site or '}', got '" + std::string(token.text) + "'");
      }
    }
    return Status::Ok();
  }

  Status ParseFrames(long long num_frames, int frames_line) {
    // Rest of the line holding the frame time.
    while (pos_ < text_.size() && text_[pos_] != '\n') {
      if (!IsSpace(text_[pos_])) return Error(line_, "unexpected text after the frame time");
      ++pos_;
    }
    motion_.values.reserve(static_cast<size_t>(num_frames) * num_channels_);
    long long frame = 0;
    while (pos_ < text_.size()) {
      // Now at a '\n' (or the end): start the next line.
      ++pos_;
      ++line_;
      const size_t line_end = std::min(text_.find('\n', pos_), text_.size());
      std::string_view line = text_.substr(pos_, line_end - pos_);
      pos_ = line_end;
      // Tokenize the line.
      int count = 0;
      size_t i = 0;
      bool blank = true;
      while (i < line.size()) {
        while (i < line.size() && IsSpace(line[i])) ++i;
        if (i >= line.size()) break;
        const size_t start = i;
        while (i < line.size() && !IsSpace(line[i])) ++i;
        blank = false;
        if (frame >= num_frames) {
          return Error(line_, "more frame lines than the " + std::to_string(num_frames) + " declared");
        }
        double value = 0.0;
        const std::string_view token = line.substr(start, i - start);
        if (!ParseDouble(token, &value)) {
          return Error(
              line_,
              "frame " + std::to_string(frame + 1) + ": expected a number, got '" + std::string(token) + "'");
        }
        if (count >= num_channels_) {
          return Error(line_,
                       "frame " + std::to_string(frame + 1) + " has more than " +
                           std::to_string(num_channels_) + " values");
        }
        motion_.values.push_back(value);
        ++count;
      }
      if (blank) continue;
      if (count != num_channels_) {
        return Error(line_,
                     "frame " + std::to_string(frame + 1) + " has " + std::to_string(count) +
                         " values, expected " + std::to_string(num_channels_));
      }
      ++frame;
    }
    if (frame != num_frames) {
      return Error(frames_line,
                   "Frames: " + std::to_string(num_frames) + " declared but " + std::to_string(frame) +
                       " frame lines found");
    }
    return Status::Ok();
  }

  std::string_view text_;
  std::string_view name_;
  size_t pos_ = 0;
  int line_ = 1;
  int num_channels_ = 0;
  BvhMotion motion_;
};

}  // namespace

StatusOr<BvhMotion> ParseBvh(std::string_view text, std::string_view name_for_errors) {
  BvhParser parser(text, name_for_errors);
  return parser.Parse();
}

StatusOr<BvhMotion> ReadBvhFile(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseBvh(text, path.string());
}

}  // namespace kinmocap
