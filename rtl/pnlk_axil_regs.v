// AXI4-Lite control slave: the Vitis HLS ap_ctrl_hs register layout plus pnlk's read-only
// status and configuration registers (docs/protocol.md; offsets from rtl/pnlk_regs.vh).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module pnlk_axil_regs #(
    parameter ADDR_W = 8                     // AXI4-Lite address width
) (
    input  wire                 clk,
    input  wire                 rst,

    // AXI4-Lite slave
    input  wire [ADDR_W-1:0]    s_axi_awaddr,
    input  wire                 s_axi_awvalid,
    output wire                 s_axi_awready,
    input  wire [31:0]          s_axi_wdata,
    input  wire [3:0]           s_axi_wstrb,
    input  wire                 s_axi_wvalid,
    output wire                 s_axi_wready,
    output wire [1:0]           s_axi_bresp,
    output wire                 s_axi_bvalid,
    input  wire                 s_axi_bready,
    input  wire [ADDR_W-1:0]    s_axi_araddr,
    input  wire                 s_axi_arvalid,
    output wire                 s_axi_arready,
    output wire [31:0]          s_axi_rdata,
    output wire [1:0]           s_axi_rresp,
    output wire                 s_axi_rvalid,
    input  wire                 s_axi_rready,

    // block control
    output wire                 ap_start,    // level: start (again) when the core is idle
    input  wire                 ap_done,     // pulse: an operation finished
    input  wire                 ap_idle,
    output wire [31:0]          mode,
    output wire [31:0]          num_points,
    output wire                 interrupt,

    // read-only values
    input  wire [3:0]           st_err,
    input  wire                 st_weights_valid,
    input  wire [31:0]          st_words,
    input  wire [31:0]          st_crc,
    input  wire [31:0]          st_points,
    input  wire [63:0]          st_cycles,
    input  wire [31:0]          cfg_format,
    input  wire [32*9-1:0]      cfg_dim,     // CFG_DIM[0..8]
    input  wire [32*8-1:0]      cfg_par,     // CFG_PAR[0..7]
    input  wire [7:0]           cfg_kind
);

`include "pnlk_regs.vh"

localparam [1:0] WR_IDLE = 2'd0, WR_DATA = 2'd1, WR_RESP = 2'd2;
localparam [1:0] RD_IDLE = 2'd0, RD_DATA = 2'd1;

reg [1:0]        wstate_reg;
reg [ADDR_W-1:0] waddr_reg;
reg [1:0]        rstate_reg;
reg [31:0]       rdata_reg;

reg        int_ap_start, int_ap_done, int_ap_ready, int_auto_restart;
reg        int_gie;
reg [1:0]  int_ier, int_isr;
reg [31:0] int_mode, int_num_points;
reg        st_start_ignored, st_bad_write;

assign s_axi_awready = (wstate_reg == WR_IDLE);
assign s_axi_wready  = (wstate_reg == WR_DATA);
assign s_axi_bvalid  = (wstate_reg == WR_RESP);
assign s_axi_bresp   = 2'b00;
assign s_axi_arready = (rstate_reg == RD_IDLE);
assign s_axi_rvalid  = (rstate_reg == RD_DATA);
assign s_axi_rdata   = rdata_reg;
assign s_axi_rresp   = 2'b00;

wire aw_hs = s_axi_awvalid && s_axi_awready;
wire w_hs  = s_axi_wvalid && s_axi_wready;
wire ar_hs = s_axi_arvalid && s_axi_arready;
wire [ADDR_W-1:0] waddr = {waddr_reg[ADDR_W-1:2], 2'b00};
wire [ADDR_W-1:0] raddr = {s_axi_araddr[ADDR_W-1:2], 2'b00};
wire [31:0] wmask = {{8{s_axi_wstrb[3]}}, {8{s_axi_wstrb[2]}}, {8{s_axi_wstrb[1]}},
                     {8{s_axi_wstrb[0]}}};

assign ap_start   = int_ap_start;
assign mode       = int_mode;
assign num_points = int_num_points;
assign interrupt  = int_gie && (|int_isr);

// write channel
always @(posedge clk) begin
    if (rst) begin
        wstate_reg <= WR_IDLE;
    end else begin
        case (wstate_reg)
            WR_IDLE: if (aw_hs) wstate_reg <= WR_DATA;
            WR_DATA: if (w_hs) wstate_reg <= WR_RESP;
            WR_RESP: if (s_axi_bready) wstate_reg <= WR_IDLE;
            default: wstate_reg <= WR_IDLE;
        endcase
    end
    if (aw_hs) begin
        waddr_reg <= s_axi_awaddr;
    end
end

wire wr_ctrl   = w_hs && (waddr == REG_AP_CTRL);
wire wr_mapped = (waddr == REG_AP_CTRL) || (waddr == REG_GIE) || (waddr == REG_IER) ||
                 (waddr == REG_ISR) || (waddr == REG_MODE) || (waddr == REG_NUM_POINTS);
wire rd_status = ar_hs && (raddr == REG_STATUS);

always @(posedge clk) begin
    if (rst) begin
        int_ap_start <= 1'b0;
        int_ap_done <= 1'b0;
        int_ap_ready <= 1'b0;
        int_auto_restart <= 1'b0;
        int_gie <= 1'b0;
        int_ier <= 2'b00;
        int_isr <= 2'b00;
        int_mode <= 32'd0;
        int_num_points <= 32'd0;
        st_start_ignored <= 1'b0;
        st_bad_write <= 1'b0;
    end else begin
        // ap_start: set by a write of 1 when idle, held until the operation ends (ap_ready)
        if (wr_ctrl && s_axi_wstrb[0] && s_axi_wdata[0] && !int_ap_start && ap_idle) begin
            int_ap_start <= 1'b1;
        end else if (ap_done && !int_auto_restart) begin
            int_ap_start <= 1'b0;
        end
        if (wr_ctrl && s_axi_wstrb[0]) begin
            int_auto_restart <= s_axi_wdata[7];
        end
        if (ap_done) begin
            int_ap_done <= 1'b1;
            int_ap_ready <= 1'b1;
        end else if (ar_hs && raddr == REG_AP_CTRL) begin
            int_ap_done <= 1'b0;
            int_ap_ready <= 1'b0;
        end
        if (w_hs && waddr == REG_GIE && s_axi_wstrb[0]) begin
            int_gie <= s_axi_wdata[0];
        end
        if (w_hs && waddr == REG_IER && s_axi_wstrb[0]) begin
            int_ier <= s_axi_wdata[1:0];
        end
        // ISR: latch enabled events; a written 1 toggles a bit
        if (int_ier[0] && ap_done) begin
            int_isr[0] <= 1'b1;
        end else if (w_hs && waddr == REG_ISR && s_axi_wstrb[0]) begin
            int_isr[0] <= int_isr[0] ^ s_axi_wdata[0];
        end
        if (int_ier[1] && ap_done) begin
            int_isr[1] <= 1'b1;
        end else if (w_hs && waddr == REG_ISR && s_axi_wstrb[0]) begin
            int_isr[1] <= int_isr[1] ^ s_axi_wdata[1];
        end
        if (w_hs && waddr == REG_MODE) begin
            int_mode <= (s_axi_wdata & wmask) | (int_mode & ~wmask);
        end
        if (w_hs && waddr == REG_NUM_POINTS) begin
            int_num_points <= (s_axi_wdata & wmask) | (int_num_points & ~wmask);
        end
        // sticky error bits, cleared when STATUS is read (a same-cycle event wins)
        if (wr_ctrl && s_axi_wstrb[0] && s_axi_wdata[0] && (int_ap_start || !ap_idle)) begin
            st_start_ignored <= 1'b1;
        end else if (rd_status) begin
            st_start_ignored <= 1'b0;
        end
        if (w_hs && !wr_mapped) begin
            st_bad_write <= 1'b1;
        end else if (rd_status) begin
            st_bad_write <= 1'b0;
        end
    end
end

// read channel
reg [31:0] rmux;
integer i;

always @(*) begin
    rmux = 32'd0;
    case (raddr)
        REG_AP_CTRL:    rmux = {24'd0, int_auto_restart, 3'd0, int_ap_ready, ap_idle, int_ap_done,
                                int_ap_start};
        REG_GIE:        rmux = {31'd0, int_gie};
        REG_IER:        rmux = {30'd0, int_ier};
        REG_ISR:        rmux = {30'd0, int_isr};
        REG_MODE:       rmux = int_mode;
        REG_NUM_POINTS: rmux = int_num_points;
        REG_STATUS:     rmux = {22'd0, st_bad_write, st_start_ignored, 2'd0, !ap_idle,
                                st_weights_valid, st_err};
        REG_WORDS:      rmux = st_words;
        REG_WEIGHT_CRC: rmux = st_crc;
        REG_POINTS:     rmux = st_points;
        REG_CYCLES_LO:  rmux = st_cycles[31:0];
        REG_CYCLES_HI:  rmux = st_cycles[63:32];
        REG_CORE_ID:    rmux = REG_CORE_ID_VALUE;
        REG_VERSION:    rmux = {8'd0, cfg_kind, REG_PROTO_MAJOR, REG_PROTO_MINOR};
        REG_CFG_FORMAT: rmux = cfg_format;
        default: begin
            for (i = 0; i < 9; i = i + 1) begin
                if (raddr == REG_CFG_DIM + {i[4:0], 3'b000}) rmux = cfg_dim[32*i +: 32];
            end
            for (i = 0; i < 8; i = i + 1) begin
                if (raddr == REG_CFG_PAR + {i[4:0], 3'b000}) rmux = cfg_par[32*i +: 32];
            end
        end
    endcase
end

always @(posedge clk) begin
    if (rst) begin
        rstate_reg <= RD_IDLE;
    end else begin
        case (rstate_reg)
            RD_IDLE: if (ar_hs) rstate_reg <= RD_DATA;
            RD_DATA: if (s_axi_rready) rstate_reg <= RD_IDLE;
            default: rstate_reg <= RD_IDLE;
        endcase
    end
    if (ar_hs) begin
        rdata_reg <= rmux;
    end
end

endmodule

`resetall
