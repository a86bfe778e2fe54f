// A lane of the max-pool as its own module; pnlk_mac_lane.v says why.
`resetall
`timescale 1ns / 1ps
`default_nettype none

// One lane of pnlk_maxpool: the running maxima of its G neurons (distributed RAM, asynchronous
// read) and, with ARG_W > 0, the index of the first point that reached each.
module pnlk_pool_lane #(
    parameter W     = 32,
    parameter G     = 4,
    parameter GA_W  = 2,                     // group address bits
    parameter ARG_W = 16,                    // 0: no index store
    parameter AW    = (ARG_W > 0) ? ARG_W : 1
) (
    input  wire             clk,
    input  wire             clear_en,        // write zeros at clear_addr
    input  wire [GA_W-1:0]  clear_addr,
    input  wire             upd_en,          // pool new_v into group upd_group
    input  wire [GA_W-1:0]  upd_group,
    input  wire [W-1:0]     new_v,
    input  wire [AW-1:0]    upd_index,
    input  wire [GA_W-1:0]  rd_group,
    output wire [W-1:0]     rd_data,
    output wire [AW-1:0]    rd_index
);

reg [W-1:0] mem [0:G-1];
wire [W-1:0] cur = mem[upd_group];
// values are ReLU outputs (>= 0), so an unsigned compare is the signed max
wire take = upd_en && new_v > cur;

always @(posedge clk) begin
    if (clear_en) begin
        mem[clear_addr] <= {W{1'b0}};
    end else if (take) begin
        mem[upd_group] <= new_v;
    end
end

assign rd_data = mem[rd_group];

generate
    if (ARG_W > 0) begin : gen_arg
        reg [AW-1:0] arg [0:G-1];

        always @(posedge clk) begin
            if (clear_en) begin
                arg[clear_addr] <= {AW{1'b0}};
            end else if (take) begin
                arg[upd_group] <= upd_index;
            end
        end

        assign rd_index = arg[rd_group];
    end else begin : gen_no_arg
        assign rd_index = {AW{1'b0}};
    end
endgenerate

endmodule

`resetall
