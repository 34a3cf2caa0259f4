#pragma once
// What papilio makes of the show's packets (docs/show-control.md): each datagram from the sACN or
// Art-Net socket goes through its decoder, the source allow-list, the patched universe's holder
// (priority, sequence, loss) and the butterfly's personality, and comes out as the ShowState the
// control loop reads once a tick, with every packet's fate counted. Pure: the receiver thread
// hands it bytes, the sender's address and the time; no sockets, no clock, no allocation once
// made.
#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "papilio/show/artnet.hpp"
#include "papilio/show/control_personality.hpp"
#include "papilio/show/direct_personality.hpp"
#include "papilio/show/e131.hpp"
#include "papilio/show/universe_input.hpp"

namespace papilio::show {

/// What to do when the source driving the butterfly is lost (silent for the loss timeout, or it
/// terminated its stream).
enum class OnLoss : std::uint8_t {
  hold,  ///< keep the last speed and tempo, and the butterfly on as it was
  rest,  ///< a rest cue, and the speed and tempo back to the config's
};

/// Which channel map a patch decodes (docs/show-control.md, "Channel map").
enum class Personality : std::uint8_t {
  control,  ///< cue, speed, tempo, intensity, e-stop: the console drives the behaviour
  direct,   ///< 16 bits per joint: the console (or a conductor) drives the joints
};

/// Where one protocol finds the butterfly.
struct Patch {
  bool enabled = false;
  std::uint16_t universe = 1;  ///< sACN 1..63999; Art-Net the 15-bit Port-Address
  int address = 1;             ///< the personality's first slot, 1..508
  double loss_timeout_s = e131::kNetworkDataLossTimeoutS;
  OnLoss on_loss = OnLoss::hold;
  std::vector<std::uint32_t> allow;  ///< IPv4 sources taken (host order); empty: any
  Personality personality = Personality::control;
  int joints = 0;  ///< direct: the joints it carries, in config order (the app sets it from [[joint]])
};

/// One OSC argument as the address map needs it: its type tag and, for a number (i, h, f, d), its
/// value. Strings, blobs and the rest carry their tag alone.
struct OscArg {
  char type = 0;
  double number = 0.0;
};

/// Why an OSC packet did nothing (docs/show-control.md, "OSC address map").
enum class OscError : std::uint8_t {
  malformed,        ///< liblo's deserialiser refused it
  bundle,           ///< a #bundle nested deeper than 4, or of more than 64 messages
  unknown_address,  ///< no such address in the map
  wrong_types,      ///< the address's type tags are other
  out_of_range,     ///< a number not finite, or outside the address's range
  remote_reset,     ///< /papilio/reset: a reset is never remote
};
inline constexpr std::size_t kOscErrorCount = static_cast<std::size_t>(OscError::remote_reset) + 1;
const char* to_string(OscError e);

/// What the show asks of the butterfly now: the loop reads it once a tick.
struct ShowState {
  bool held = false;             ///< a source drives the personality
  ControlLevels levels;          ///< its slots' last decoding (kept on a loss with OnLoss::hold)
  std::uint32_t cue_serial = 0;  ///< one more for each new cue: the loop acts on a change
  Cue cue = Cue::none;           ///< the newest cue
  std::uint8_t cue_arg = 0;
  std::uint32_t loss_serial = 0;   ///< one more for each loss of the driving source
  OnLoss on_loss = OnLoss::hold;   ///< what the newest loss asks for
  std::uint32_t estop_serial = 0;  ///< one more for each one-shot software e-stop (OSC /papilio/estop)
};

/// The direct personality's newest frame: what the node's joints follow (docs/show-control.md).
struct DirectState {
  bool held = false;              ///< a live source drives the joints
  DirectLevels levels;            ///< the newest frame applied (kept on a loss)
  std::uint32_t serial = 0;       ///< one more for each frame applied
  std::uint8_t sequence = 0;      ///< the newest frame's sequence number, as its source sent it
  double arrival_s = 0.0;         ///< when it became the node's: its packet's arrival, or its sync packet's
  std::uint32_t loss_serial = 0;  ///< one more for each loss of the driving source
  OnLoss on_loss = OnLoss::hold;  ///< what a loss asks for
  std::uint32_t replaced = 0;     ///< frames held for a sync that never acted: replaced (11.2.1), or lost
};

/// Every packet's fate, for `papilio status` and the run summary.
struct ShowCounters {
  std::uint64_t received = 0;   ///< datagrams, both protocols
  std::uint64_t accepted = 0;   ///< that drove the personality
  std::uint64_t malformed = 0;  ///< refused by a decoder (by rule in the arrays below)
  std::array<std::uint64_t, e131::kErrorCount> e131_errors{};
  std::array<std::uint64_t, artnet::kErrorCount> artnet_errors{};
  std::array<std::uint64_t, kVerdictCount> verdicts{};     ///< what a patched universe made of them
  std::uint64_t not_allowed = 0;                           ///< from a source off the allow-list
  std::uint64_t other_universe = 0;                        ///< well-formed, for a universe papilio is not patched to
  std::uint64_t sync = 0;                                  ///< E1.31 universe sync and ArtSync packets received
  std::uint64_t sync_ignored = 0;                          ///< of them, from another source, or E1.31's address 0
  std::uint64_t held_for_sync = 0;                         ///< data held until its sync packet (E1.31 6.2.4.1, ArtSync)
  std::uint64_t synced = 0;                                ///< held data a sync packet released: syncs acted on
  std::uint64_t sync_replaced = 0;                         ///< held data that never acted: replaced (11.2.1), or lost
  std::uint64_t sync_timeouts = 0;                         ///< sync lost: none for 2.5 s (E1.31) or 4 s (ArtSync)
  std::uint64_t discovery = 0;                             ///< E1.31 universe discovery
  std::uint64_t poll = 0;                                  ///< ArtPoll (papilio does not answer: it sends nothing)
  std::uint64_t other_opcode = 0;                          ///< Art-Net packets of other kinds
  std::uint64_t losses = 0;                                ///< the driving source lost (timeout or terminated)
  std::uint64_t cues = 0;                                  ///< cues the show gave
  std::uint64_t osc_messages = 0;                          ///< OSC messages that did what their address says
  std::array<std::uint64_t, kOscErrorCount> osc_errors{};  ///< OSC refused, by OscError
};

class ShowInputs {
 public:
  ShowInputs(Patch sacn, Patch artnet);

  /// One E1.31 datagram from `from_ip` (IPv4, host order), received at `now_s`.
  void on_e131(std::span<const std::uint8_t> datagram, std::uint32_t from_ip, double now_s);
  /// One Art-Net datagram from `from_ip`:`from_port`, received at `now_s`.
  void on_artnet(std::span<const std::uint8_t> datagram, std::uint32_t from_ip, std::uint16_t from_port, double now_s);
  /// One OSC message, already deserialised (osc_liblo.hpp), from `from_ip`. `allow`: [osc]'s
  /// allow-list (empty: any).
  void on_osc(std::string_view path, std::span<const OscArg> args, std::uint32_t from_ip,
              const std::vector<std::uint32_t>& allow);
  /// An OSC datagram that never became a message (malformed, or a bundle): counted.
  void osc_refused(OscError why);
  /// Time passes with no packet: a holder silent for its loss timeout is lost.
  void expire(double now_s);

  const ShowState& state() const { return state_; }
  /// The direct personality's newest frame (a patch with Personality::direct).
  const DirectState& direct() const { return direct_; }
  /// The synchronisation address of the newest data packet on the sACN universe (0: none): the
  /// receiver joins its multicast group, where the sync packets come (section 6.3.3.1).
  std::uint16_t sync_address() const { return sync_.wanted; }
  const ShowCounters& counters() const { return counters_; }
  /// Datagrams a decoder or the OSC address map refused, and the newest one's protocol ("E1.31",
  /// "Art-Net", "OSC") and rule (to_string of its error), for the receiver's log.
  std::uint64_t refusals() const { return refusals_; }
  const char* last_refusal_protocol() const { return refusal_protocol_; }
  const char* last_refusal_rule() const { return refusal_rule_; }

 private:
  struct Port {
    Patch patch;
    UniverseInput universe;
  };
  // E1.31 universe synchronisation (section 11) on the sACN universe: the sync stream last seen,
  // and a frame held for it.
  struct Sync {
    std::uint16_t wanted = 0;   // the newest data packet's synchronisation address
    std::uint16_t address = 0;  // the address of the sync packets coming from the holder (0: none yet)
    SourceId source{};
    double last_s = 0.0;        // the newest such sync packet's arrival
    bool synchronised = false;  // a frame was released by a sync: section 11.1's synchronised state
    bool pending = false;       // an accepted frame waits for its sync packet
    std::uint16_t pending_address = 0;
    bool pending_force = false;  // its Force_Synchronization bit
    std::uint8_t pending_sequence = 0;
    bool timed_out = false;  // the sync packets stopped (counted once, until the next one)
  };
  // Art-Net 4's ArtSync on the Art-Net universe ("Managing Synchronous and non-Synchronous modes"):
  // non-synchronous until the holder's first ArtSync, then each ArtDmx waits for the next one.
  struct ArtSync {
    bool synchronous = false;
    double last_s = 0.0;   // the newest ArtSync taken
    bool pending = false;  // an accepted ArtDmx waits for it
    std::uint8_t pending_sequence = 0;
  };
  bool allowed(const Patch& p, std::uint32_t ip);
  void new_cue(Cue c, std::uint8_t arg);
  /// Offers a packet to the port's universe; true when it was accepted.
  bool offer(Port& port, const Offer& o, double now_s);
  /// The port's universe's levels become the personality's: its cue and faders, or its joints.
  void apply(Port& port, std::uint8_t sequence, double now_s);
  /// An accepted E1.31 data packet: acted on now, or held for its sync packet (section 11).
  void synchronise(const e131::Data& d, const SourceId& source, double now_s);
  void on_e131_sync(const e131::Packet& p, double now_s);
  bool sync_active(std::uint16_t address, const SourceId& source, double now_s) const;
  /// E1.31: counts the end of synchronisation (section 11.1.2) once, when the sync packets stop.
  void e131_sync_expire(double now_s);
  /// An accepted ArtDmx: output at once, or held for the next ArtSync in synchronous mode.
  void artsync_dmx(std::uint8_t sequence, double now_s);
  void on_artsync(std::uint32_t from_ip, double now_s);
  /// Art-Net 4: no ArtSync for 4 s, and the port is non-synchronous again; a held ArtDmx goes out.
  void artsync_expire(double now_s);
  void lost(const Port& port);

  Port sacn_, artnet_;
  ShowState state_;
  DirectState direct_;
  Sync sync_;
  ArtSync artsync_;
  ShowCounters counters_;
  void refused(const char* protocol, const char* rule);
  std::uint64_t refusals_ = 0;
  const char* refusal_protocol_ = "";
  const char* refusal_rule_ = "";
  Cue last_cue_ = Cue::none;  // the cue slot's band last seen: a cue is a change into a band
  std::uint8_t last_cue_arg_ = 0;
};

}  // namespace papilio::show
