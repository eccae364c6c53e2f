// magstride-flash-faults (tools/flash-faults): seeded fault trials against the
// real bootloader logic and the real host client (fault_rig.h). Each trial:
//
//   1. a boot with the old image v1 installed (two trials in three) or a
//      blank one, BOOT held; the client flashes a new image v2 (random size)
//      while one fault strikes, chosen by the trial's kind:
//        power_mid_segment   power lost while a segment is programmed into
//                            staging (a part of its words written)
//        power_mid_erase     ... while a page is erased (staging, journal, slot)
//        power_mid_verify    ... while kVerify reads staging
//        power_mid_install   ... during kInstall's slot erase, copy or check
//        power_mid_journal   ... while a journal word is programmed
//        bus_cut             every frame lost from a random frame on
//        corrupt_byte        one data bit flipped in one segment's frame
//        wrong_hardware, bad_signature, digest_mismatch
//                            v2 replaced by an image for another board, with
//                            a damaged signature, or a payload that does not
//                            match its digest
//      The operation or frame hit is drawn uniformly among those of its kind
//      in a fault-free run of the same trial.
//   2. the boot restarts without BOOT: "bootable" when it either starts an
//      application whose slot bytes are exactly v1 or v2, or waits for an
//      update (and, had v1 been there, it never waits while a wrong image
//      was the fault: v1 must start then);
//   3. the boot restarts with BOOT held and the client flashes v2 again: it
//      must complete ("resumed" when it continued from a non-zero offset),
//      and the next plain restart must start v2.
//   "bricked": step 2 started something else, or step 3 failed.
//   "lost_old": v1 was installed and the restart waited instead of starting
//   v1 or v2 (allowed by the rule, but this design never needs it: the slot
//   is only written once v2 is verified, and a cut copy is finished).
//
// Exit status: 0 when no trial bricked, 1 when one did, 2 on bad usage.
#include <sodium.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "firmware/bootloader/signing_public_key.h"
#include "firmware/bootloader/image_check.h"
#include "tools/flash_faults/fault_rig.h"

namespace {

using namespace magstride;
using namespace magstride::faults;
using boot::FlashOp;

const char* const kKinds[] = {"power_mid_segment", "power_mid_erase",  "power_mid_verify", "power_mid_install",
                              "power_mid_journal", "bus_cut",          "corrupt_byte",     "wrong_hardware",
                              "bad_signature",     "digest_mismatch"};
constexpr int kKindCount = sizeof kKinds / sizeof kKinds[0];

struct Counts {
  int trials = 0, bootable = 0, bricked = 0, resumed = 0;
  int started_old = 0, started_new = 0, waited = 0, lost_old = 0, first_run_ok = 0;
};

struct Trial {
  int kind = 0;
  bool had_old = false;
  bool bootable = false, bricked = false, resumed = false, first_ok = false;
  const char* after = "";  // what the restart did: "old", "new", "wait", "other"
  std::string why;
};

std::vector<uint8_t> read_secret_key(const std::string& path) {
  std::ifstream in(path);
  std::string hex;
  in >> hex;
  std::vector<uint8_t> key;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) key.push_back(static_cast<uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  return key;
}

bool in_region(const boot::Region& r, uint32_t offset) { return offset >= r.offset && offset < r.end(); }

// Does this flash operation belong to the power-cut kind?
bool op_of_kind(int kind, const boot::FlashOpRecord& op, const boot::FlashLayout& l) {
  const bool journal = in_region(l.journal, op.offset);
  switch (kind) {
    case 0: return op.op == FlashOp::kProgram && in_region(l.staging, op.offset);
    case 1: return op.op == FlashOp::kErase;
    case 2: return op.phase == static_cast<int>(boot::Opcode::kVerify);
    case 3: return op.phase == static_cast<int>(boot::Opcode::kInstall) && !journal;
    case 4: return op.op == FlashOp::kProgram && journal;
    default: return false;
  }
}

// The fault-free run of the trial: the flash operations and frames it takes.
struct Reference {
  std::vector<boot::FlashOpRecord> ops;
  uint64_t frames = 0;
  std::vector<uint64_t> data_frames;  // the bus's indices of the host's BootData frames
};

Reference reference_run(const std::vector<uint8_t>& start, const std::vector<uint8_t>& image, uint32_t bitrate) {
  Rig rig(start, bitrate);
  rig.reset(true);
  rig.flash.clear_log();
  rig.flash.set_logging(true);
  const uint64_t frames_before = rig.bus.frames();
  Reference ref;
  const ClientRun run = run_client(rig, image);
  ref.ops = rig.flash.log();
  ref.frames = rig.bus.frames() - frames_before;
  ref.data_frames = rig.bus.data_frames();
  (void)run;
  return ref;
}

// Where the fault of a power-cut kind lands: an operation index, counted from
// after the reset.
bool pick_op(int kind, const Reference& ref, const boot::FlashLayout& l, std::mt19937_64& rng, uint64_t* at) {
  std::vector<uint64_t> candidates;
  for (uint64_t i = 0; i < ref.ops.size(); ++i) {
    if (op_of_kind(kind, ref.ops[i], l)) candidates.push_back(i);
  }
  if (candidates.empty()) return false;
  *at = candidates[rng() % candidates.size()];
  return true;
}

// The wrong image of kinds 7-9, made from v2.
std::vector<uint8_t> wrong_image(int kind, const ImageSpec& v2, const std::vector<uint8_t>& key, std::mt19937_64& rng) {
  ImageSpec s = v2;
  if (kind == 7) s.hardware_id = kHardwareId ^ 0x100u;
  std::vector<uint8_t> img = make_image(s, key);
  if (kind == 8) img[image::kSignatureOffset + rng() % image::kSignatureBytes] ^= static_cast<uint8_t>(1u << (rng() % 8));
  if (kind == 9) img[image::kHeaderBytes + rng() % v2.payload_bytes] ^= static_cast<uint8_t>(1u << (rng() % 8));
  return img;
}

// Step 2: the restart without BOOT.
void check_restart(Rig& rig, const std::vector<uint8_t>& v1, const std::vector<uint8_t>& v2, Trial* t) {
  const BootDecision d = rig.reset(false);
  if (d == BootDecision::kWait) {
    t->after = "wait";
    t->bootable = !(t->had_old && t->kind >= 7);
    if (!t->bootable) t->why = "the old image no longer starts after a refused image";
    return;
  }
  const boot::ImageExpect expect{boot::ImageTarget::kApplication, kHardwareId, boot::kSigningPublicKey, 0};
  const bool valid = boot::check_image(rig.flash, rig.flash.layout().application, expect) == boot::BootStatus::kOk;
  if (valid && t->had_old && slot_holds(rig.flash, v1)) {
    t->after = "old";
  } else if (valid && slot_holds(rig.flash, v2)) {
    t->after = "new";
  } else {
    t->after = "other";
    t->why = "started an application that is neither the old nor the new image";
    return;
  }
  t->bootable = true;
}

Trial run_trial(int index, uint64_t seed, const std::vector<uint8_t>& key, uint32_t bitrate) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(index));
  Trial t;
  t.kind = index % kKindCount;
  t.had_old = (index / kKindCount) % 3 != 2;
  const ImageSpec s1{static_cast<uint32_t>(2000 + rng() % 30000), 1, kHardwareId, rng()};
  const ImageSpec s2{static_cast<uint32_t>(2000 + rng() % 30000), 2, kHardwareId, rng()};
  const std::vector<uint8_t> v1 = make_image(s1, key), v2 = make_image(s2, key);
  std::vector<uint8_t> start(boot::kBoardLayout.total_bytes(), 0xFFu);
  if (t.had_old) std::copy(v1.begin(), v1.end(), start.begin() + boot::kBoardLayout.application.offset);
  const std::vector<uint8_t> first = t.kind >= 7 ? wrong_image(t.kind, s2, key, rng) : v2;

  Rig rig(start, bitrate);
  rig.reset(true);
  if (t.kind <= 6) {
    const Reference ref = reference_run(start, first, bitrate);
    BusFaults bf;
    uint64_t op = 0;
    if (t.kind <= 4 && !pick_op(t.kind, ref, rig.flash.layout(), rng, &op)) {
      t.why = "no flash operation of this kind in the run";
      t.bricked = true;
      return t;
    }
    if (t.kind <= 4) rig.flash.arm_cut(op, rng());
    if (t.kind == 5) bf.cut_from_frame = rig.bus.frames() + rng() % ref.frames;
    if (t.kind == 6) {
      bf.corrupt_frame = ref.data_frames.at(rng() % ref.data_frames.size());
      bf.corrupt_byte = 1 + static_cast<int>(rng() % 7);
      bf.corrupt_bit = static_cast<int>(rng() % 8);
    }
    rig.bus.set_faults(bf);
  }
  t.first_ok = run_client(rig, first).ok;
  rig.bus.set_faults(BusFaults{});
  rig.flash.disarm();

  check_restart(rig, v1, v2, &t);
  rig.reset(true);
  const ClientRun again = run_client(rig, v2);
  t.resumed = again.ok && again.resumed_from > 0;
  const bool starts_new = again.ok && rig.reset(false) == BootDecision::kStartApplication && slot_holds(rig.flash, v2);
  if (!starts_new && t.why.empty()) {
    t.why = std::string("could not be flashed afterwards: ") + boot::step_status_name(again.step.status) + " " +
            boot::boot_status_name(again.step.boot) + " at opcode " + std::to_string(static_cast<int>(again.step.op));
  }
  t.bricked = !t.bootable || !starts_new;
  return t;
}

void add(Counts* c, const Trial& t) {
  ++c->trials;
  c->bootable += t.bootable;
  c->bricked += t.bricked;
  c->resumed += t.resumed;
  c->first_run_ok += t.first_ok;
  c->started_old += std::string(t.after) == "old";
  c->started_new += std::string(t.after) == "new";
  c->waited += std::string(t.after) == "wait";
  c->lost_old += t.had_old && std::string(t.after) == "wait";
}

nlohmann::json to_json(const Counts& c) {
  return {{"trials", c.trials},           {"bootable", c.bootable},       {"bricked", c.bricked},
          {"resumed", c.resumed},         {"started_old", c.started_old}, {"started_new", c.started_new},
          {"waited", c.waited},           {"lost_old", c.lost_old},     {"first_run_ok", c.first_run_ok}};
}

void print_table(const Counts& total, const std::vector<Counts>& by_kind) {
  std::printf("%-18s %6s %8s %7s %7s %11s %11s %6s %8s %12s\n", "fault", "trials", "bootable", "bricked", "resumed",
              "started_old", "started_new", "waited", "lost_old", "first_run_ok");
  auto row = [](const char* name, const Counts& c) {
    std::printf("%-18s %6d %8d %7d %7d %11d %11d %6d %8d %12d\n", name, c.trials, c.bootable, c.bricked, c.resumed,
                c.started_old, c.started_new, c.waited, c.lost_old, c.first_run_ok);
  };
  for (int k = 0; k < kKindCount; ++k) row(kKinds[k], by_kind[static_cast<size_t>(k)]);
  row("all", total);
}

// A clean transfer of a full application slot's image: frames and bus time.
nlohmann::json full_image_figures(const std::vector<uint8_t>& key, uint32_t bitrate) {
  const uint32_t payload = boot::kBoardLayout.application.bytes - image::kHeaderBytes;
  const std::vector<uint8_t> img = make_image(ImageSpec{payload, 1, kHardwareId, 99}, key);
  Rig rig(std::vector<uint8_t>(boot::kBoardLayout.total_bytes(), 0xFFu), bitrate);
  rig.reset(true);
  const uint64_t t0 = rig.bus.now_us(), f0 = rig.bus.frames();
  const ClientRun run = run_client(rig, img);
  return {{"image_bytes", img.size()}, {"ok", run.ok}, {"frames", rig.bus.frames() - f0},
          {"bus_seconds", static_cast<double>(rig.bus.now_us() - t0) / 1e6}, {"bitrate", bitrate},
          {"bits_per_frame", kBitsPerFrame}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Seeded fault trials against the bootloader (power cuts mid-segment, mid-erase,\n"
      "mid-verify, mid-install, mid-journal; a bus cut; a corrupted byte; wrong images).\n"
      "After each fault the boot restarts: it must start the old or the new image or wait\n"
      "for an update, and the client must then flash it. Exit 1 if any trial bricked.",
      "flash-faults"};
  int trials = 200;
  uint64_t seed = 1;
  uint32_t bitrate = 500000;
  bool json = false, verbose = false, full = false;
  std::string key_path = MAGSTRIDE_DEV_SECRET_KEY_FILE;
  app.add_option("--trials", trials, "number of trials (default 200)")->check(CLI::Range(1, 1000000));
  app.add_option("--seed", seed, "seed of the trials (default 1)");
  app.add_option("--bitrate", bitrate, "CAN bit rate for the simulated bus time (default 500000)")
      ->check(CLI::Range(10000u, 1000000u));
  app.add_option("--key", key_path, "Ed25519 secret key (hex) that signs the images (default: the dev key)");
  app.add_flag("--json", json, "print one JSON object: trials, bootable, bricked, resumed, by_kind, ...");
  app.add_flag("--full-image", full, "also time a clean transfer of a full application slot's image");
  app.add_flag("--verbose", verbose, "one line per trial on stderr");
  CLI11_PARSE(app, argc, argv);
  if (sodium_init() < 0) {
    std::fprintf(stderr, "flash-faults: libsodium failed to initialise\n");
    return 2;
  }
  const std::vector<uint8_t> key = read_secret_key(key_path);
  if (key.size() != 64) {
    std::fprintf(stderr, "flash-faults: --key %s: not 128 hex digits\n", key_path.c_str());
    return 2;
  }
  Counts total;
  std::vector<Counts> by_kind(kKindCount);
  nlohmann::json bricked_trials = nlohmann::json::array();
  for (int i = 0; i < trials; ++i) {
    const Trial t = run_trial(i, seed, key, bitrate);
    add(&total, t);
    add(&by_kind[static_cast<size_t>(t.kind)], t);
    if (t.bricked) bricked_trials.push_back({{"trial", i}, {"kind", kKinds[t.kind]}, {"why", t.why}});
    if (verbose || t.bricked) {
      std::fprintf(stderr, "trial %d %s%s: restart %s, resumed %d%s%s\n", i, kKinds[t.kind], t.had_old ? "" : " (blank)",
                   t.after, t.resumed, t.bricked ? " BRICKED: " : "", t.why.c_str());
    }
  }
  if (json) {
    nlohmann::json out = to_json(total);
    out["seed"] = seed;
    nlohmann::json kinds;
    for (int k = 0; k < kKindCount; ++k) kinds[kKinds[k]] = to_json(by_kind[static_cast<size_t>(k)]);
    out["by_kind"] = kinds;
    out["bricked_trials"] = bricked_trials;
    if (full) out["full_image"] = full_image_figures(key, bitrate);
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    print_table(total, by_kind);
    if (full) std::printf("full image: %s\n", full_image_figures(key, bitrate).dump().c_str());
  }
  return total.bricked == 0 ? 0 : 1;
}
