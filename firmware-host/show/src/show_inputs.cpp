#include "papilio/show/show_inputs.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace papilio::show {

namespace {

// Art-Net has no CID: a source is its address and port. The address comes first, so an ArtSync
// (which names no universe) can be matched to the ArtDmx's source by its first four bytes.
SourceId artnet_source(std::uint32_t ip, std::uint16_t port) {
  SourceId id{};
  for (int i = 0; i < 4; ++i) id[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(ip >> (24 - 8 * i));
  id[4] = static_cast<std::uint8_t>(port >> 8);
  id[5] = static_cast<std::uint8_t>(port);
  return id;
}

std::uint32_t artnet_ip(const SourceId& id) {
  return (std::uint32_t{id[0]} << 24) | (std::uint32_t{id[1]} << 16) | (std::uint32_t{id[2]} << 8) | id[3];
}

}  // namespace

ShowInputs::ShowInputs(Patch sacn, Patch artnet)
    : sacn_{std::move(sacn), UniverseInput(0.0)}, artnet_{std::move(artnet), UniverseInput(0.0)} {
  sacn_.universe = UniverseInput(sacn_.patch.loss_timeout_s);
  artnet_.universe = UniverseInput(artnet_.patch.loss_timeout_s);
}

bool ShowInputs::allowed(const Patch& p, std::uint32_t ip) {
  if (p.allow.empty() || std::find(p.allow.begin(), p.allow.end(), ip) != p.allow.end()) return true;
  ++counters_.not_allowed;
  return false;
}

void ShowInputs::lost(const Port& port) {
  ++counters_.losses;
  ++state_.loss_serial;
  state_.held = sacn_.universe.held() || artnet_.universe.held();
  state_.on_loss = port.patch.on_loss;
  if (port.patch.on_loss == OnLoss::rest) state_.levels = ControlLevels{};
  // The next source's cue slot counts as new: it has not been seen.
  last_cue_ = Cue::none;
  if (port.patch.personality == Personality::direct) {
    direct_.held = state_.held;
    direct_.on_loss = port.patch.on_loss;
    ++direct_.loss_serial;
  }
  // A frame held for a sync from the lost source is dropped with it (and counted as the frames
  // replaced while held are); the next source starts unsynchronised (section 11.1.1: synchronise
  // only once its first sync packet came).
  if (&port == &sacn_) {
    if (sync_.pending) {
      ++counters_.sync_replaced;
      if (port.patch.personality == Personality::direct) ++direct_.replaced;
    }
    sync_ = Sync{};
  }
  // The same for a frame waiting for an ArtSync; the next source starts non-synchronous, as a node
  // does at power on, until its own first ArtSync.
  if (&port == &artnet_) {
    if (artsync_.pending) {
      ++counters_.sync_replaced;
      if (port.patch.personality == Personality::direct) ++direct_.replaced;
    }
    artsync_ = ArtSync{};
  }
}

void ShowInputs::refused(const char* protocol, const char* rule) {
  ++refusals_;
  refusal_protocol_ = protocol;
  refusal_rule_ = rule;
}

void ShowInputs::new_cue(Cue c, std::uint8_t arg) {
  state_.cue = c;
  state_.cue_arg = arg;
  ++state_.cue_serial;
  ++counters_.cues;
}

bool ShowInputs::offer(Port& port, const Offer& o, double now_s) {
  if (port.universe.expire(now_s)) lost(port);
  const bool was_held = port.universe.held();
  const Verdict v = port.universe.offer(o, now_s);
  ++counters_.verdicts[static_cast<std::size_t>(v)];
  if (was_held && !port.universe.held()) lost(port);  // the holder terminated its stream
  if (v != Verdict::accepted) return false;
  ++counters_.accepted;
  return true;
}

void ShowInputs::apply(Port& port, std::uint8_t sequence, double now_s) {
  state_.held = true;
  if (port.patch.personality == Personality::direct) {
    direct_.held = true;
    direct_.levels = decode_direct(port.universe.levels(), port.patch.address, port.patch.joints);
    direct_.sequence = sequence;
    direct_.arrival_s = now_s;
    ++direct_.serial;
    return;
  }
  state_.levels = decode_control(port.universe.levels(), port.patch.address);
  const ControlLevels& c = state_.levels;
  if (c.cue != Cue::none && (c.cue != last_cue_ || c.cue_arg != last_cue_arg_)) new_cue(c.cue, c.cue_arg);
  last_cue_ = c.cue;
  last_cue_arg_ = c.cue_arg;
}

bool ShowInputs::sync_active(std::uint16_t address, const SourceId& source, double now_s) const {
  // Section 11.1.2: synchronisation stops when no sync packet came for E131_NETWORK_DATA_LOSS_TIMEOUT.
  return sync_.address == address && sync_.source == source && now_s - sync_.last_s < e131::kNetworkDataLossTimeoutS;
}

void ShowInputs::e131_sync_expire(double now_s) {
  if (sync_.address == 0 || sync_.timed_out || now_s - sync_.last_s < e131::kNetworkDataLossTimeoutS) return;
  sync_.timed_out = true;
  ++counters_.sync_timeouts;
}

void ShowInputs::synchronise(const e131::Data& d, const SourceId& source, double now_s) {
  e131_sync_expire(now_s);
  sync_.wanted = d.sync_address;
  if (d.sync_address == 0) {
    // Section 6.2.4.1: an unsynchronised packet discards any data waiting, and is acted on at once.
    sync_.pending = false;
    sync_.synchronised = false;
    apply(sacn_, d.sequence, now_s);
    return;
  }
  const bool active = sync_active(d.sync_address, source, now_s);
  // Section 11.1.2: with synchronisation lost, a receiver that was synchronised holds new data
  // until it resumes, unless the source set Force_Synchronization (section 6.2.6, bit 5).
  if (!active && sync_.synchronised && d.force_sync) sync_.synchronised = false;
  if (active || sync_.synchronised) {
    // Held until the sync packet; a newer packet replaces an older one still waiting (11.2.1).
    if (sync_.pending) {
      ++counters_.sync_replaced;
      if (sacn_.patch.personality == Personality::direct) ++direct_.replaced;
    }
    sync_.pending = true;
    sync_.pending_address = d.sync_address;
    sync_.pending_force = d.force_sync;
    sync_.pending_sequence = d.sequence;
    ++counters_.held_for_sync;
    return;
  }
  // Section 6.2.4.1: no synchronisation before the first sync packet with that address came.
  apply(sacn_, d.sequence, now_s);
}

void ShowInputs::on_e131_sync(const e131::Packet& p, double now_s) {
  ++counters_.sync;
  // Section 6.3.3.1: a sync packet with address 0 is meaningless, and ignored. Only the holder's
  // sync packets release its data.
  if (p.sync.sync_address == 0 || !sacn_.universe.held() || p.cid != sacn_.universe.holder()) {
    ++counters_.sync_ignored;
    return;
  }
  e131_sync_expire(now_s);  // a stop before this packet is counted, even if no tick looked
  sync_.address = p.sync.sync_address;
  sync_.source = p.cid;
  sync_.last_s = now_s;
  sync_.timed_out = false;
  if (!sync_.pending || sync_.pending_address != p.sync.sync_address) return;
  sync_.pending = false;
  sync_.synchronised = true;
  ++counters_.synced;
  apply(sacn_, sync_.pending_sequence, now_s);
}

void ShowInputs::on_e131(std::span<const std::uint8_t> datagram, std::uint32_t from_ip, double now_s) {
  ++counters_.received;
  const e131::Packet p = e131::decode(datagram);
  if (!p.ok()) {
    ++counters_.malformed;
    ++counters_.e131_errors[static_cast<std::size_t>(p.error)];
    refused("E1.31", e131::to_string(p.error));
    return;
  }
  if (!sacn_.patch.enabled || !allowed(sacn_.patch, from_ip)) return;
  if (p.kind == e131::Kind::sync) {
    on_e131_sync(p, now_s);
    return;
  }
  if (p.kind == e131::Kind::discovery) {
    ++counters_.discovery;
    return;
  }
  if (p.data.universe != sacn_.patch.universe) {
    ++counters_.other_universe;
    return;
  }
  Offer o;
  o.source = p.cid;
  o.priority = p.data.priority;
  o.sequence = p.data.sequence;
  o.preview = p.data.preview;
  o.terminated = p.data.terminated;
  o.start_code = p.data.start_code;
  o.slots = p.data.slots;
  if (offer(sacn_, o, now_s)) synchronise(p.data, p.cid, now_s);
}

void ShowInputs::on_artnet(std::span<const std::uint8_t> datagram, std::uint32_t from_ip, std::uint16_t from_port,
                           double now_s) {
  ++counters_.received;
  const artnet::Packet p = artnet::decode(datagram);
  if (!p.ok()) {
    ++counters_.malformed;
    ++counters_.artnet_errors[static_cast<std::size_t>(p.error)];
    refused("Art-Net", artnet::to_string(p.error));
    return;
  }
  if (!artnet_.patch.enabled || !allowed(artnet_.patch, from_ip)) return;
  switch (p.kind) {
    case artnet::Kind::sync: on_artsync(from_ip, now_s); return;
    case artnet::Kind::poll: ++counters_.poll; return;
    case artnet::Kind::other: ++counters_.other_opcode; return;
    case artnet::Kind::dmx: break;
  }
  if (p.dmx.port_address != artnet_.patch.universe) {
    ++counters_.other_universe;
    return;
  }
  Offer o;
  o.source = artnet_source(from_ip, from_port);
  o.priority = 100;
  o.sequenced = p.dmx.sequence != 0;
  o.sequence = p.dmx.sequence;
  o.slots = p.dmx.slots;
  if (offer(artnet_, o, now_s)) artsync_dmx(p.dmx.sequence, now_s);
}

// Art-Net 4, ArtSync, "Managing Synchronous and non-Synchronous modes" and "Multiple controllers".
void ShowInputs::artsync_expire(double now_s) {
  if (!artsync_.synchronous || now_s - artsync_.last_s < artnet::kSyncTimeoutS) return;
  // "a node shall time out to non-synchronous operation if an ArtSync is not received for 4
  // seconds or more": the ArtDmx waiting is output now, as it would have been without ArtSync.
  artsync_.synchronous = false;
  ++counters_.sync_timeouts;
  if (!artsync_.pending) return;
  artsync_.pending = false;
  apply(artnet_, artsync_.pending_sequence, now_s);
}

void ShowInputs::artsync_dmx(std::uint8_t sequence, double now_s) {
  artsync_expire(now_s);
  // Non-synchronous (at power on, and after the time-out): "ArtDmx packets will be immediately
  // processed and output".
  if (!artsync_.synchronous) {
    apply(artnet_, sequence, now_s);
    return;
  }
  // Synchronous: "received ArtDmx packets will be buffered and output when the next ArtSync is
  // received"; of several, the newest (its levels are the universe's already).
  if (artsync_.pending) {
    ++counters_.sync_replaced;
    if (artnet_.patch.personality == Personality::direct) ++direct_.replaced;
  }
  artsync_.pending = true;
  artsync_.pending_sequence = sequence;
  ++counters_.held_for_sync;
}

void ShowInputs::on_artsync(std::uint32_t from_ip, double now_s) {
  ++counters_.sync;
  // "a node shall compare the source IP of the ArtSync to the source IP of the most recent ArtDmx
  // packet. The ArtSync shall be ignored if the IP addresses do not match." The ArtDmx the port
  // outputs are its holder's (papilio merges no streams, so there is no merging to ignore it for).
  if (!artnet_.universe.held() || artnet_ip(artnet_.universe.holder()) != from_ip) {
    ++counters_.sync_ignored;
    return;
  }
  artsync_expire(now_s);        // a time-out before this ArtSync is counted, even if no tick looked
  artsync_.synchronous = true;  // "When a node receives an ArtSync packet it should transfer to synchronous operation"
  artsync_.last_s = now_s;
  if (!artsync_.pending) return;
  artsync_.pending = false;
  ++counters_.synced;
  apply(artnet_, artsync_.pending_sequence, now_s);
}

const char* to_string(OscError e) {
  switch (e) {
    case OscError::malformed: return "malformed";
    case OscError::bundle: return "bundle";
    case OscError::unknown_address: return "unknown_address";
    case OscError::wrong_types: return "wrong_types";
    case OscError::out_of_range: return "out_of_range";
    case OscError::remote_reset: return "remote_reset";
  }
  return "?";
}

void ShowInputs::osc_refused(OscError why) {
  ++counters_.received;
  ++counters_.osc_errors[static_cast<std::size_t>(why)];
  if (why == OscError::malformed) ++counters_.malformed;
  refused("OSC", to_string(why));
}

namespace {
bool is_number(char t) { return t == 'i' || t == 'h' || t == 'f' || t == 'd'; }
}  // namespace

void ShowInputs::on_osc(std::string_view path, std::span<const OscArg> args, std::uint32_t from_ip,
                        const std::vector<std::uint32_t>& allow) {
  ++counters_.received;
  if (!allow.empty() && std::find(allow.begin(), allow.end(), from_ip) == allow.end()) {
    ++counters_.not_allowed;
    return;
  }
  const auto refuse = [&](OscError e) {
    ++counters_.osc_errors[static_cast<std::size_t>(e)];
    refused("OSC", to_string(e));
  };
  // The address map (docs/show-control.md): cues take no argument, faders one number.
  struct Cued {
    std::string_view path;
    Cue cue;
  };
  static constexpr Cued kCues[] = {{"/papilio/wake", Cue::wake},
                                   {"/papilio/rest", Cue::rest},
                                   {"/papilio/flee", Cue::flee},
                                   {"/papilio/stop", Cue::stop}};
  for (const Cued& c : kCues) {
    if (path != c.path) continue;
    if (!args.empty()) return refuse(OscError::wrong_types);
    new_cue(c.cue, 0);
    ++counters_.osc_messages;
    ++counters_.accepted;
    return;
  }
  if (path == "/papilio/reset") return refuse(OscError::remote_reset);
  if (path == "/papilio/estop") {
    // Any arguments at all: an e-stop asked for is never refused for its form.
    ++state_.estop_serial;
    ++counters_.osc_messages;
    ++counters_.accepted;
    return;
  }
  if (path == "/papilio/speed/auto" || path == "/papilio/tempo/auto") {
    if (!args.empty()) return refuse(OscError::wrong_types);
    (path == "/papilio/speed/auto" ? state_.levels.speed : state_.levels.tempo).reset();
    ++counters_.osc_messages;
    ++counters_.accepted;
    return;
  }
  struct Fader {
    std::string_view path;
    double lo, hi;
  };
  static constexpr Fader kFaders[] = {{"/papilio/speed", 0.0, 1.0},
                                      {"/papilio/tempo", 0.0, 3.0},
                                      {"/papilio/intensity", 0.0, 1.0},
                                      {"/papilio/keypoint", 0.0, 99.0}};
  for (const Fader& f : kFaders) {
    if (path != f.path) continue;
    if (args.size() != 1 || !is_number(args[0].type)) return refuse(OscError::wrong_types);
    const double v = args[0].number;
    if (!std::isfinite(v) || v < f.lo || v > f.hi) return refuse(OscError::out_of_range);
    if (path == "/papilio/keypoint") {
      if (v != std::floor(v)) return refuse(OscError::out_of_range);
      new_cue(Cue::path, static_cast<std::uint8_t>(v));
    } else if (path == "/papilio/speed") {
      state_.levels.speed = v;
    } else if (path == "/papilio/tempo") {
      state_.levels.tempo = v;
    } else {
      state_.levels.intensity = v;
    }
    ++counters_.osc_messages;
    ++counters_.accepted;
    return;
  }
  refuse(OscError::unknown_address);
}

void ShowInputs::expire(double now_s) {
  for (Port* port : {&sacn_, &artnet_})
    if (port->universe.expire(now_s)) lost(*port);
  e131_sync_expire(now_s);
  artsync_expire(now_s);
  // Synchronisation lost (section 11.1.2) with a frame waiting whose source set
  // Force_Synchronization: it need not wait for a sync packet any more.
  if (sync_.pending && sync_.pending_force && !sync_active(sync_.pending_address, sync_.source, now_s)) {
    sync_.pending = false;
    sync_.synchronised = false;
    apply(sacn_, sync_.pending_sequence, now_s);
  }
}

}  // namespace papilio::show
