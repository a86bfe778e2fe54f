// Build configuration of the HLS core: word format, layer widths and multipliers per layer.
//
// Every value is a macro that a -D on the command line overrides (the C-simulation build and
// hls/run_hls.tcl both do), so one source builds every variant:
//
//   PNLK_W       word width W, 16..32                       (default 32)
//   PNLK_F       fraction bits F, 0..W-2                    (default W/2 - 1, the paper's rule)
//   PNLK_L       number of layers L, 1..8                   (default 5)
//   PNLK_D1..D8  layer widths D_1..D_L (D_0 = 3 is fixed)   (default 64-64-64-128-1024)
//   PNLK_B1..B8  parallel multipliers B_l of layer l        (default 1-4-4-8-128)
//
// B_l must divide D_l; for a hidden layer (l < L) also B_l <= D_{l-1}, because a group's B
// results leave one per cycle while the next group consumes its D_{l-1} inputs (the RTL core
// has the same rule). Widths and parallelism past L are ignored.
#ifndef PNLK_CONFIG_H
#define PNLK_CONFIG_H

#ifndef PNLK_W
#define PNLK_W 32
#endif
#ifndef PNLK_F
#define PNLK_F (PNLK_W / 2 - 1)
#endif
#ifndef PNLK_L
#define PNLK_L 5
#endif

// The paper's 3-64-64-64-128-1024. For PointNetLK_Revisited's 3-64-128-1024 build with
// -DPNLK_L=3 -DPNLK_D1=64 -DPNLK_D2=128 -DPNLK_D3=1024 (and B_l to match, e.g. 1-8-128).
#ifndef PNLK_D1
#define PNLK_D1 64
#endif
#ifndef PNLK_D2
#define PNLK_D2 64
#endif
#ifndef PNLK_D3
#define PNLK_D3 64
#endif
#ifndef PNLK_D4
#define PNLK_D4 128
#endif
#ifndef PNLK_D5
#define PNLK_D5 1024
#endif
#ifndef PNLK_D6
#define PNLK_D6 0
#endif
#ifndef PNLK_D7
#define PNLK_D7 0
#endif
#ifndef PNLK_D8
#define PNLK_D8 0
#endif

// Defaults balance the paper's model at about 1024 cycles per point per stage:
// 3*64/1 = 192, 64*64/4 = 1024, 64*64/4 = 1024, 64*128/8 = 1024, 128*1024/128 = 1024.
#ifndef PNLK_B1
#define PNLK_B1 1
#endif
#ifndef PNLK_B2
#define PNLK_B2 4
#endif
#ifndef PNLK_B3
#define PNLK_B3 4
#endif
#ifndef PNLK_B4
#define PNLK_B4 8
#endif
#ifndef PNLK_B5
#define PNLK_B5 128
#endif
#ifndef PNLK_B6
#define PNLK_B6 1
#endif
#ifndef PNLK_B7
#define PNLK_B7 1
#endif
#ifndef PNLK_B8
#define PNLK_B8 1
#endif

// Inputs per point of each layer (token pasting cannot compute l - 1).
#define PNLK_D0 3
#define PNLK_DIN1 PNLK_D0
#define PNLK_DIN2 PNLK_D1
#define PNLK_DIN3 PNLK_D2
#define PNLK_DIN4 PNLK_D3
#define PNLK_DIN5 PNLK_D4
#define PNLK_DIN6 PNLK_D5
#define PNLK_DIN7 PNLK_D6
#define PNLK_DIN8 PNLK_D7

// Core kind reported in VERSION.KIND (docs/protocol.md: 1 = handwritten RTL, 2 = HLS).
#define PNLK_KIND_HLS 2

#if PNLK_W < 16 || PNLK_W > 32
#error "PNLK_W must be 16..32"
#endif
#if PNLK_F < 0 || PNLK_F > PNLK_W - 2
#error "PNLK_F must be 0..W-2"
#endif
#if PNLK_L < 1 || PNLK_L > 8
#error "PNLK_L must be 1..8"
#endif

#endif  // PNLK_CONFIG_H
