#pragma once
// The window's process keeps the memory its heap frees (glibc's allocator), so that what a frame
// or a repaint frees is reused by the next one instead of going back to the kernel and being
// faulted in again page by page.
//
// Why: drawing a frame with a software rasterizer (Mesa's llvmpipe, the GL of a machine without a
// GPU or of Xvfb) allocates and frees tens of MiB on the window's thread, and Qt 3D draws on that
// thread. By default glibc returns the top of the heap to the kernel once 128 KiB of it is free
// (the trim threshold) and maps every block above its mapping threshold afresh. On a virtual
// machine a first touch of a page can cost ~8 us (measured on the CI's 2-core guest), so the same
// frame of a 1-hour run's 3D view cost 34-110 ms from run to run under Xvfb, and 33-39 ms with
// the freed memory kept. The event loop's p99 over the 1-hour circle at maximum speed (xcb,
// llvmpipe) went from 106-163 ms to 55-66 ms in three interleaved pairs; resident memory grew by
// ~30 MiB. Offscreen (no rasterizer) it made no difference beyond the noise. With the software
// path budget (SceneView::kSoftwarePathPoints) it still lowers that p99: 22-27 against 28-40 ms
// in four interleaved pairs (docs/architecture.md, "A software rasterizer draws on the window's
// thread").
namespace quadtrack::ui {

/// Heap memory glibc keeps mapped after a free (M_TRIM_THRESHOLD).
inline constexpr int kKeptFreeHeapBytes = 64 << 20;
/// Blocks from this size on are mapped on their own and returned when freed (M_MMAP_THRESHOLD):
/// glibc's own upper bound for the threshold it otherwise adapts, which setting the trim
/// threshold freezes at its 128 KiB start.
inline constexpr int kOwnMappingFromBytes = 32 << 20;

/// Sets the two thresholds above, once, before the window is built. Leaves the allocator alone
/// (and returns false) when GLIBC_TUNABLES already sets it, so that a user's own tuning wins, and
/// where the C library is not glibc.
bool keepFreedHeapMapped();

}  // namespace quadtrack::ui
