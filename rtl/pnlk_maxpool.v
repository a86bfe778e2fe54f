// Streaming max-pool: K = G*B running maxima, updated one B-wide group result per cycle, and
// (ARG_W > 0) the arg-max of each: the index of the first point that reached the maximum.
//
// Lane b holds neurons n = g*B + b at address g (distributed RAM: asynchronous read). The store
// is cleared in G cycles before each extraction and read out as G words of B lanes. A value
// replaces the stored one only if it is strictly greater, so a later point that ties keeps the
// earlier index, and a neuron that stays 0 keeps index 0 (the tie rule of docs/protocol.md).
// The index store rides on the same write enable: it adds no cycle and no compare.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module pnlk_maxpool #(
    parameter W     = 32,                    // word width
    parameter B     = 256,                   // lanes (the last layer's parallelism)
    parameter G     = 4,                     // groups: K / B
    parameter IDX_W = 16,                    // width of group indices
    parameter ARG_W = 16,                    // bits of the arg-max index; 0 = no arg-max
    parameter AW    = (ARG_W > 0) ? ARG_W : 1  // port width of the index (1 when unused)
) (
    input  wire                 clk,

    input  wire                 clear_en,    // write zeros at clear_addr in every lane
    input  wire [IDX_W-1:0]     clear_addr,

    input  wire                 upd_en,      // pool a group result
    input  wire [IDX_W-1:0]     upd_group,
    input  wire [B*W-1:0]       upd_data,
    input  wire [AW-1:0]        upd_index,   // the point the group result belongs to

    input  wire [IDX_W-1:0]     rd_group,    // read a whole group (asynchronous)
    output wire [B*W-1:0]       rd_data,
    output wire [B*AW-1:0]      rd_index     // its arg-max indices (0 when ARG_W = 0)
);

localparam GA_W = $clog2(G > 1 ? G : 2);

genvar b;
generate
    for (b = 0; b < B; b = b + 1) begin : gen_lane
        pnlk_pool_lane #(.W(W), .G(G), .GA_W(GA_W), .ARG_W(ARG_W), .AW(AW)) u_lane (
            .clk(clk),
            .clear_en(clear_en),
            .clear_addr(clear_addr[GA_W-1:0]),
            .upd_en(upd_en),
            .upd_group(upd_group[GA_W-1:0]),
            .new_v(upd_data[b*W +: W]),
            .upd_index(upd_index),
            .rd_group(rd_group[GA_W-1:0]),
            .rd_data(rd_data[b*W +: W]),
            .rd_index(rd_index[b*AW +: AW])
        );
    end
endgenerate

endmodule

`resetall
