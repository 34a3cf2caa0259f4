#pragma once
// One universe as a receiver keeps it: which source holds it, that source's sequence, and when it
// was last heard (docs/show-control.md, "Two sources" and "Loss of signal"). The merge rule is
// E1.31's highest priority wins (ANSI E1.31-2018 section 6.2.3); between sources at the same
// priority, the one that holds the universe keeps it and the other is refused until the holder
// falls silent or terminates. papilio never merges HTP: a cue or speed slot is not a dimmer, and
// the highest of two cues is no cue either source meant. Pure: time comes in as an argument.
#include <array>
#include <cstdint>
#include <span>

namespace papilio::show {

/// A source's identity: an E1.31 CID, or for Art-Net (which has none) the sender's address.
using SourceId = std::array<std::uint8_t, 16>;

/// What became of one packet offered to the universe.
enum class Verdict : std::uint8_t {
  accepted,        ///< its levels are the universe's now
  out_of_order,    ///< an old or repeated sequence number (E1.31 section 6.7.2)
  lower_priority,  ///< another source holds the universe at a higher priority
  refused_source,  ///< another source holds it at the same priority
  terminated,      ///< the holder said it is leaving (Stream_Terminated): the universe is lost
  preview,         ///< Preview_Data: for visualisers, not for the show (section 6.2.6)
  start_code,      ///< a start code other than 0: not level data (section 7.7)
};
inline constexpr std::size_t kVerdictCount = static_cast<std::size_t>(Verdict::start_code) + 1;
const char* to_string(Verdict v);

/// One packet's fields that the universe's bookkeeping needs.
struct Offer {
  SourceId source{};
  std::uint8_t priority = 100;  ///< Art-Net: always 100
  bool sequenced = true;        ///< false: the sender does not number its packets (Art-Net 0)
  std::uint8_t sequence = 0;
  bool preview = false, terminated = false;
  std::uint8_t start_code = 0;
  std::span<const std::uint8_t> slots;
};

class UniverseInput {
 public:
  /// `loss_timeout_s`: a holder silent this long is lost (E1.31's 2.5 s by default).
  explicit UniverseInput(double loss_timeout_s = 2.5) : loss_timeout_s_(loss_timeout_s) {}

  /// Offers a packet received at `now_s`. Only an accepted packet changes levels().
  Verdict offer(const Offer& o, double now_s);
  /// The holder has been silent for the loss timeout at `now_s`: lets the universe go. True once,
  /// when it was held until now.
  bool expire(double now_s);

  /// A source holds the universe.
  bool held() const { return held_; }
  /// The source that holds it (meaningful while held()).
  const SourceId& holder() const { return holder_; }
  /// The last accepted packet's slots (512, zero past what it carried).
  std::span<const std::uint8_t> levels() const { return levels_; }

 private:
  void release() { held_ = false; }

  double loss_timeout_s_;
  bool held_ = false;
  SourceId holder_{};
  std::uint8_t priority_ = 0;
  bool have_sequence_ = false;
  std::uint8_t sequence_ = 0;
  double last_heard_s_ = 0.0;
  std::array<std::uint8_t, 512> levels_{};
};

}  // namespace papilio::show
