// Full-frame co-simulation harness (testbench code, not part of the design).
//
// Plays the two cameras from image files and the host from the documented random generator, and
// records every disparity beat and every line's statistics into a text file, so that the simulator
// runs at its own speed: neither cocotb nor the C++ main below touch the design once a frame runs.
//
// The clock (10 ns) and the reset are generated here, so no simulator callback runs per clock
// edge: under cocotb, Python only wakes when a line finishes; built with `verilator --binary` (or
// run by vvp without cocotb) the same model is the native reference.
//
// Plusargs: +left=FILE +right=FILE (one hex byte per line, row-major, HEIGHT x WIDTH), +out=FILE,
// +seed=N, +sel_start=N +sel_stop=N +sel_step=N, +lines=N (how many lines the selection holds),
// +finish (end the simulation when the frame is done, for runs without cocotb).
// Faults (default none): +starve=N holds the host's random bytes back in about N of 256 cycles (a
// starved random FIFO), +cam_gap=N leaves about N of 256 camera cycles without a pixel (gaps inside
// and between lines), +backpressure=N holds the disparity output's ready low in about N of 256
// cycles (a slow consumer), all drawn from a xorshift32 seeded by +fault_seed=N; they change timing
// only.
// +reset_at=N asserts the reset for 4 cycles when the frame's cycle count reaches N (once): the
// design, the host generators, the cameras and this record all start again, and the record notes
// "R N", so that what follows is a whole frame again (the reader drops what came before).
// The camera sends the lines of one frame in order, each as soon as the design's line_ready allows,
// one pixel per clock on both cameras at once.
`timescale 1ns/1ps
module cosim_tb #(parameter WIDTH = 640, parameter HEIGHT = 480, parameter DISP_BITS = 240,
                  parameter PAYLOAD_BITS = 262, parameter GEN_BITS = 7, parameter COST_BITS = 26,
                  parameter LEVEL_BITS = 14);
    reg        clk = 1'b0;
    reg        por = 1'b1;          // power-on reset
    reg [2:0]  reset_hold = 3'd0;   // the +reset_at fault's reset, counting down
    wire       rst = por | (reset_hold != 3'd0);
    reg        run = 1'b0;
    reg        frame_done   /*verilator public_flat_rw*/ = 1'b0;
    reg [31:0] frame_cycles /*verilator public_flat_rw*/ = 32'd0;
    reg [15:0] lines_done   /*verilator public_flat_rw*/ = 16'd0;
    reg        finish_at_end;
    always #5 clk = ~clk;
    initial begin
        finish_at_end = $test$plusargs("finish");
        #40 por = 1'b0;
        run = 1'b1;
    end
    reg [7:0] left_img  [0:WIDTH*HEIGHT-1];
    reg [7:0] right_img [0:WIDTH*HEIGHT-1];
    reg [1023:0] left_file, right_file, out_file;
    integer fd, seed, sel_start, sel_stop, sel_step, n_lines, starve, cam_gap, backpressure, fault_seed,
            reset_at;
    initial begin
        if (!$value$plusargs("reset_at=%d", reset_at)) reset_at = 0;
        if (!$value$plusargs("starve=%d", starve)) starve = 0;
        if (!$value$plusargs("cam_gap=%d", cam_gap)) cam_gap = 0;
        if (!$value$plusargs("backpressure=%d", backpressure)) backpressure = 0;
        if (!$value$plusargs("fault_seed=%d", fault_seed)) fault_seed = 1;
        if (!$value$plusargs("left=%s", left_file)) $fatal(1, "cosim_tb: +left=FILE missing");
        if (!$value$plusargs("right=%s", right_file)) $fatal(1, "cosim_tb: +right=FILE missing");
        if (!$value$plusargs("out=%s", out_file)) $fatal(1, "cosim_tb: +out=FILE missing");
        if (!$value$plusargs("seed=%d", seed)) seed = 0;
        if (!$value$plusargs("sel_start=%d", sel_start)) sel_start = 0;
        if (!$value$plusargs("sel_stop=%d", sel_stop)) sel_stop = HEIGHT;
        if (!$value$plusargs("sel_step=%d", sel_step)) sel_step = 1;
        if (!$value$plusargs("lines=%d", n_lines)) n_lines = HEIGHT;
        $readmemh(left_file, left_img);
        $readmemh(right_file, right_img);
        fd = $fopen(out_file, "w");
        if (fd == 0) $fatal(1, "cosim_tb: cannot write the output file");
    end

    // ---- the faults: a xorshift32 per cycle ----
    reg [31:0] fault_rng = 32'd1;
    reg        fault_init = 1'b0;
    wire [31:0] fr1 = fault_rng ^ (fault_rng << 13);
    wire [31:0] fr2 = fr1 ^ (fr1 >> 17);
    wire [31:0] fault_next = fr2 ^ (fr2 << 5);
    always @(posedge clk) begin
        if (!fault_init) begin
            fault_rng <= (fault_seed == 0) ? 32'd1 : fault_seed[31:0];
            fault_init <= 1'b1;
        end else
            fault_rng <= fault_next;
    end
    wire       host_enable = ({24'd0, fault_rng[7:0]} >= starve);
    wire       cam_hold = ({24'd0, fault_rng[15:8]} < cam_gap);
    wire       disp_ready = ({24'd0, fault_rng[23:16]} >= backpressure);

    // ---- the cameras ----
    reg        sending;
    reg        frame_sent;
    reg [15:0] y;
    reg [15:0] x;
    wire       line_ready;
    wire       pix_valid = sending && !cam_hold;
    wire [31:0] addr = y * WIDTH + x;
    wire       first = (x == 0);
    wire       last = (x == WIDTH - 1);
    wire       frame = (y == 0) && first;
    wire [10:0] left_payload  = {frame, last, first, left_img[addr]};
    wire [10:0] right_payload = {frame, last, first, right_img[addr]};
    always @(posedge clk) begin
        if (rst) begin
            sending <= 1'b0; frame_sent <= 1'b0; y <= 16'd0; x <= 16'd0;
        end else if (run && !frame_sent) begin
            if (!sending) begin
                if (line_ready) sending <= 1'b1;
            end else if (cam_hold) begin
                // a gap: no pixel this cycle
            end else if (last) begin
                sending <= 1'b0; x <= 16'd0;
                if (y == HEIGHT - 1) frame_sent <= 1'b1; else y <= y + 16'd1;
            end else begin
                x <= x + 16'd1;
            end
        end
    end

    // ---- the design: the top level with the host's generator of each line engine ----
    wire        line_done, disp_valid, busy;
    wire [PAYLOAD_BITS-1:0] disp_payload;
    wire [31:0] line_cycles;
    wire [GEN_BITS-1:0]   line_generations;
    wire [COST_BITS-1:0]  line_best_cost;
    seeing_eye_cosim dut (
        .clk(clk), .rst(rst),
        .seed(seed[31:0]), .host_enable(host_enable),
        .cam_left__valid(pix_valid), .cam_left__payload(left_payload),
        .cam_right__valid(pix_valid), .cam_right__payload(right_payload),
        .line_ready(line_ready),
        .sel_start(sel_start[15:0]), .sel_stop(sel_stop[15:0]), .sel_step(sel_step[15:0]),
        .disp__valid(disp_valid), .disp__ready(disp_ready), .disp__payload(disp_payload),
        .line_done(line_done), .line_cycles(line_cycles), .line_generations(line_generations),
        .line_best_cost(line_best_cost), .busy(busy)
    );

    // ---- the reset fault ----
    reg reset_fired = 1'b0;
    always @(posedge clk) begin
        if (reset_hold != 3'd0)
            reset_hold <= reset_hold - 3'd1;
        else if (!por && !reset_fired && reset_at > 0 && frame_cycles == reset_at[31:0]) begin
            reset_fired <= 1'b1;
            reset_hold <= 3'd4;
            $fdisplay(fd, "R %0d", frame_cycles);
        end
    end

    // ---- the record ----
    always @(posedge clk) begin
        if (rst) begin
            frame_done <= 1'b0; frame_cycles <= 32'd0; lines_done <= 16'd0;
        end else begin
            if (run && !frame_done)
                frame_cycles <= frame_cycles + 32'd1;
            if (disp_valid && disp_ready)
                $fdisplay(fd, "D %0d %0d %h", disp_payload[DISP_BITS+15:DISP_BITS],
                          disp_payload[PAYLOAD_BITS-2:DISP_BITS+16], disp_payload[DISP_BITS-1:0]);
            if (line_done) begin
                $fdisplay(fd, "L %0d %0d %0d %0d %0d", disp_payload[DISP_BITS+15:DISP_BITS], line_cycles,
                          line_generations, line_best_cost, frame_cycles);
                lines_done <= lines_done + 16'd1;
                if (lines_done + 16'd1 == n_lines[15:0]) begin
                    frame_done <= 1'b1;
                    $fdisplay(fd, "F %0d", frame_cycles + 32'd1);
                    $fflush(fd);
                    if (finish_at_end) $finish;
                end
            end
        end
    end
endmodule
