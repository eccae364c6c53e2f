/* insn_budget: a QEMU TCG plugin that counts guest instructions exactly and
 * splits them by the firmware's marker functions (tools/budgets):
 *   cycle=ADDR,cycle_end=ADDR   one fixed-rate cycle (the SysTick handler's work)
 *   fit=ADDR,fit_end=ADDR       one deferred T_c/C_c fit in thread mode; the
 *                               cycles that preempt it are subtracted
 * At exit it prints one JSON line on QEMU's stderr.
 *
 * The plugin API is QEMU's C ABI (plugin API version 1, QEMU 7.2); the few
 * declarations used are written out here from its documentation because
 * Debian ships the emulator without qemu-plugin.h. */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb* tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void* userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void* userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb* tb, enum qemu_plugin_op op, void* ptr,
                                              uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn* insn, qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void* userdata);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb* tb);
struct qemu_plugin_insn* qemu_plugin_tb_get_insn(const struct qemu_plugin_tb* tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn* insn);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void* userdata);
void qemu_plugin_outs(const char* string);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

enum { kCycle, kCycleEnd, kFit, kFitEnd, kMarkers };
static uint64_t marker_addr[kMarkers];
static uint64_t total;  /* instructions executed, whole TBs at their start */
static uint64_t cycle_start, cycles, cycle_sum, cycle_max;
static uint64_t fit_start, fit_nested, fits, fit_max, fit_sum;
static bool in_cycle, in_fit;

static void on_marker(unsigned int vcpu, void* udata) {
  (void)vcpu;
  switch ((int)(intptr_t)udata) {
    case kCycle:
      cycle_start = total;
      in_cycle = true;
      break;
    case kCycleEnd:
      if (in_cycle) {
        const uint64_t n = total - cycle_start;
        ++cycles;
        cycle_sum += n;
        if (n > cycle_max) cycle_max = n;
        if (in_fit) fit_nested += n;
      }
      in_cycle = false;
      break;
    case kFit:
      fit_start = total;
      fit_nested = 0;
      in_fit = true;
      break;
    case kFitEnd:
      if (in_fit) {
        const uint64_t n = total - fit_start - fit_nested;
        ++fits;
        fit_sum += n;
        if (n > fit_max) fit_max = n;
      }
      in_fit = false;
      break;
  }
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb* tb) {
  (void)id;
  const size_t n = qemu_plugin_tb_n_insns(tb);
  qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &total, n);
  for (size_t i = 0; i < n; ++i) {
    struct qemu_plugin_insn* insn = qemu_plugin_tb_get_insn(tb, i);
    const uint64_t pc = qemu_plugin_insn_vaddr(insn);
    for (int m = 0; m < kMarkers; ++m)
      if (marker_addr[m] != 0 && pc == marker_addr[m])
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_marker, QEMU_PLUGIN_CB_NO_REGS, (void*)(intptr_t)m);
  }
}

static void on_exit_cb(qemu_plugin_id_t id, void* p) {
  (void)id;
  (void)p;
  char line[512];
  snprintf(line, sizeof line,
           "{\"insn_budget\": {\"total\": %" PRIu64 ", \"cycles\": %" PRIu64 ", \"cycle_mean\": %.1f, \"cycle_max\": %" PRIu64
           ", \"fits\": %" PRIu64 ", \"fit_mean\": %.1f, \"fit_max\": %" PRIu64 "}}\n",
           total, cycles, cycles ? (double)cycle_sum / (double)cycles : 0.0, cycle_max, fits,
           fits ? (double)fit_sum / (double)fits : 0.0, fit_max);
  qemu_plugin_outs(line);
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t* info,
                                                               int argc, char** argv) {
  (void)info;
  static const char* names[kMarkers] = {"cycle=", "cycle_end=", "fit=", "fit_end="};
  for (int i = 0; i < argc; ++i) {
    bool known = false;
    for (int m = 0; m < kMarkers; ++m) {
      const size_t len = strlen(names[m]);
      if (strncmp(argv[i], names[m], len) == 0) {
        /* Thumb function addresses carry bit 0; instructions do not. */
        marker_addr[m] = strtoull(argv[i] + len, NULL, 0) & ~(uint64_t)1;
        known = true;
      }
    }
    if (!known) {
      fprintf(stderr, "insn_budget: unknown argument '%s'\n", argv[i]);
      return -1;
    }
  }
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
  qemu_plugin_register_atexit_cb(id, on_exit_cb, NULL);
  return 0;
}
