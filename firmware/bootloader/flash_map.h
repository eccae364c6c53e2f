// Where the bootloader keeps what (docs/bootloader.md has why). One layout
// type, two instances: the Cortex-M7 board's (addresses in its flash) and the
// posix port's (offsets in a file, with slots large enough for a Linux
// executable). Every region starts and ends on an erase page.
//
//   region       what                                     written by
//   bootloader   this program                             never (the bench's SWD)
//   journal      the staging record and the per-segment   the bootloader, NOR style:
//                marks (all pages but the last), the       erase a page, then program
//                install records (the last page)           each word once
//   calibration  the calibration image (header + blob)    install (copy from staging)
//   application  the application image (header + code)   install (copy from staging)
//   staging      where a transfer lands; verified before  kBegin (erase), kSegment
//                anything is copied out of it
//
// An update never writes the slot it is replacing until the new image is
// whole and verified in staging, and a copy cut by a reset is finished at the
// next start from staging (MCUboot's "overwrite-only" upgrade): every state a
// power loss can leave is "old image", "new image" or "copy to finish".
#pragma once

#include <cstdint>

namespace magstride::boot {

struct Region {
  uint32_t offset = 0, bytes = 0;
  constexpr uint32_t end() const { return offset + bytes; }
  constexpr bool contains(uint32_t at, uint32_t n) const { return at >= offset && n <= bytes && at - offset <= bytes - n; }
};

struct FlashLayout {
  uint32_t base_address = 0;  // where offset 0 is in the CPU's address space (0 for the file)
  uint32_t page_bytes = 0;    // the erase unit
  Region bootloader, journal, calibration, application, staging;
  constexpr uint32_t total_bytes() const { return staging.end(); }
};

// The board: 1 MiB of flash in 4 KiB pages (mps2-an500's SSRAM1 in QEMU; the
// STM32F7's sectors are larger and uneven, so its port maps them onto this
// layout with the same rule: erase before the first program of a page).
constexpr FlashLayout kBoardLayout{
    0x00000000u, 0x1000u,
    /*bootloader*/ {0x00000u, 0x10000u},   // 64 KiB
    /*journal*/ {0x10000u, 0x2000u},       // 2 pages
    /*calibration*/ {0x12000u, 0x12000u},  // 72 KiB: the largest blob (62,660 B) + header
    /*application*/ {0x24000u, 0x48000u},  // 288 KiB: the 256 KiB image budget + header + margin
    /*staging*/ {0x6C000u, 0x48000u},      // as large as the largest slot
};
constexpr uint32_t kBoardAppVectorsAddress = kBoardLayout.base_address + kBoardLayout.application.offset + 512u;

// The posix port: the same regions in a file, slots of 3 MiB (the posix
// application is a ~1 MiB x86-64 executable).
constexpr FlashLayout kPosixLayout{
    0u, 0x1000u,
    /*bootloader*/ {0x000000u, 0x1000u},  // nothing lives here in the file; kept so offsets match in kind
    /*journal*/ {0x001000u, 0x5000u},     // 4 pages of marks (3072 segments) + the install page
    /*calibration*/ {0x006000u, 0x12000u},
    /*application*/ {0x018000u, 0x300000u},
    /*staging*/ {0x318000u, 0x300000u},
};

// The journal's words (docs/bootloader.md): each is programmed once after its
// page is erased; a word that is neither erased (0xFFFFFFFF) nor its exact
// mark reads as "not done" (a program cut by a power loss).
constexpr uint32_t kErasedWord = 0xFFFFFFFFu;
constexpr uint32_t kSegmentDoneMark = 0x5E6D0000u;  // | segment index (< 0x10000)
constexpr uint32_t kMaxSegments = 0x1000u;           // the mark's index field

}  // namespace magstride::boot
