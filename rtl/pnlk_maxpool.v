// Streaming max-pool: K = G*B running maxima, updated one B-wide group result per cycle.
//
// Lane b holds neurons n = g*B + b at address g (distributed RAM: asynchronous read). The store
// is cleared in G cycles before each extraction and read out as G words of B lanes.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module pnlk_maxpool #(
    parameter W     = 32,                    // word width
    parameter B     = 256,                   // lanes (the last layer's parallelism)
    parameter G     = 4,                     // groups: K / B
    parameter IDX_W = 16                     // width of group indices
) (
    input  wire                 clk,

    input  wire                 clear_en,    // write zeros at clear_addr in every lane
    input  wire [IDX_W-1:0]     clear_addr,

    input  wire                 upd_en,      // pool a group result
    input  wire [IDX_W-1:0]     upd_group,
    input  wire [B*W-1:0]       upd_data,

    input  wire [IDX_W-1:0]     rd_group,    // read a whole group (asynchronous)
    output wire [B*W-1:0]       rd_data
);

localparam GA_W = $clog2(G > 1 ? G : 2);

genvar b;
generate
    for (b = 0; b < B; b = b + 1) begin : gen_lane
        reg [W-1:0] mem [0:G-1];
        wire [W-1:0] cur = mem[upd_group[GA_W-1:0]];
        wire [W-1:0] new_v = upd_data[b*W +: W];

        // values are ReLU outputs (>= 0), so an unsigned compare is the signed max
        always @(posedge clk) begin
            if (clear_en) begin
                mem[clear_addr[GA_W-1:0]] <= {W{1'b0}};
            end else if (upd_en && new_v > cur) begin
                mem[upd_group[GA_W-1:0]] <= new_v;
            end
        end

        assign rd_data[b*W +: W] = mem[rd_group[GA_W-1:0]];
    end
endgenerate

endmodule

`resetall
