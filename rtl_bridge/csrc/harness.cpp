// C++ harness of the verilated detector core (rtl_bridge/rtl/uavmod_core.v) with a pybind11 binding.
//
// One VerilatedContext and one model per Harness object (no globals). Inputs are changed while the clock is low,
// half a period away from the rising edge. The whole frame loop (pixel stream, external GMM memory, mask and box
// collection) runs here, in C++. The external memory (two banks of W*H words of 48*K bits) sits behind the core's
// valid/ready memory port (read request AR, read data R, write W; rtl/cmc_gmm_memory_controller.v): a pipelined
// memory with a configurable read latency (the word of a request accepted at rising edge n is offered from the
// cycle after edge n + latency - 1 on, so latency 1 = a synchronous SRAM) and random stalls (with probability p per
// cycle each: ar_ready low, the response withheld, w_ready low; a seeded xorshift generator, so a run is
// reproducible). Defaults: latency 1, no stalls. A protocol monitor checks the core's side of the handshakes
// (valid held with stable address and data until accepted, nothing outstanding at frame_done). Tracing is compiled in only when UAVTB_TRACE is defined (a separate cached build): VCD, or FST when
// UAVTB_TRACE_FST is defined too (verilator --trace-fst).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "Vuavmod_core.h"
#include "verilated.h"
#ifdef UAVTB_TRACE
#ifdef UAVTB_TRACE_FST
#include "verilated_fst_c.h"
using TraceFile = VerilatedFstC;
#else
#include "verilated_vcd_c.h"
using TraceFile = VerilatedVcdC;
#endif
#endif

#ifndef UAVTB_MODNAME
#error "UAVTB_MODNAME must name the Python module"
#endif

namespace py = pybind11;

namespace {

constexpr int kW = UAVTB_W;
constexpr int kH = UAVTB_H;
constexpr int kK = UAVTB_K;
constexpr int kPixW = UAVTB_PIXW;
constexpr int kWordBits = 48 * kK;
constexpr int kWords = (kWordBits + 31) / 32;
constexpr int kMaxLatency = 4096;
constexpr double kMaxStall = 0.95;
// read responses in flight in the memory model (the core bounds them by its read queue, 2^RQB <= 1024)
constexpr size_t kRespRing = 8192;

uint32_t xorshift(uint32_t& r) {
    r ^= r << 13;
    r ^= r >> 17;
    r ^= r << 5;
    return r;
}

// ---- port access for any Verilator port type (CData/SData/IData/QData/VlWide) ----
template <typename T>
void set_port(T& port, const uint32_t* w) {
    if constexpr (std::is_integral_v<T>) {
        uint64_t v = w[0];
        if constexpr (sizeof(T) > 4) v |= static_cast<uint64_t>(w[1]) << 32;
        port = static_cast<T>(v);
    } else {
        for (int i = 0; i < kWords; ++i) port[i] = w[i];
    }
}
template <typename T>
void get_port(const T& port, uint32_t* w) {
    if constexpr (std::is_integral_v<T>) {
        uint64_t v = static_cast<uint64_t>(port);
        w[0] = static_cast<uint32_t>(v);
        if constexpr (kWords > 1) w[1] = static_cast<uint32_t>(v >> 32);
    } else {
        for (int i = 0; i < kWords; ++i) w[i] = port[i];
    }
}

class Harness {
public:
    // power_up_seed: 0 = every register and memory of the core starts at zero; otherwise they start at pseudo-random
    // values from this seed (the core is verilated with --x-initial unique), as on an FPGA or ASIC without
    // initialisation, before the reset below.
    // mem_latency: read latency in cycles (1..kMaxLatency); mem_stall: probability per cycle of each stall
    // (0..kMaxStall); mem_seed: seed of the stalls' generator.
    explicit Harness(uint32_t power_up_seed = 0, int mem_latency = 1, double mem_stall = 0.0, uint32_t mem_seed = 1)
        : ctx_(std::make_unique<VerilatedContext>()) {
        if (mem_latency < 1 || mem_latency > kMaxLatency)
            throw std::invalid_argument("Harness: expected mem_latency in 1.." + std::to_string(kMaxLatency) +
                                        " cycles, found " + std::to_string(mem_latency));
        if (!(mem_stall >= 0.0 && mem_stall <= kMaxStall))
            throw std::invalid_argument("Harness: expected mem_stall in [0, " + std::to_string(kMaxStall) +
                                        "], found " + std::to_string(mem_stall));
        mem_latency_ = mem_latency;
        stall_thr_ = static_cast<uint32_t>(mem_stall * 4294967296.0 > 4294967295.0 ? 4294967295.0
                                                                                    : mem_stall * 4294967296.0);
        mem_rng_ = mem_seed | 1u;
        resp_.resize(kRespRing);
        ctx_->debug(0);
        if (power_up_seed != 0) {
            ctx_->randReset(2);
            ctx_->randSeed(static_cast<int>(power_up_seed & 0x7FFFFFFFu));
        } else {
            ctx_->randReset(0);
        }
#ifdef UAVTB_TRACE
        ctx_->traceEverOn(true);
#endif
        top_ = std::make_unique<Vuavmod_core>(ctx_.get(), "core");
        mem_.assign(static_cast<size_t>(2) * kW * kH * kWords, 0u);
        if (power_up_seed != 0) {  // the external memory powers up random too
            uint32_t r = power_up_seed | 1u;
            for (auto& v : mem_) {
                r ^= r << 13;
                r ^= r >> 17;
                r ^= r << 5;
                v = r;
            }
            // keep the words' unused top bits at zero, as the core writes them
            if (kWordBits % 32)
                for (size_t i = kWords - 1; i < mem_.size(); i += kWords) v_mask(mem_[i]);
        }
        top_->clk = 0;
        top_->rst = 1;
        top_->pix_valid = 0;
        top_->mem_ar_ready = 0;
        top_->mem_r_valid = 0;
        top_->mem_w_ready = 0;
        top_->eval();
        for (int i = 0; i < 4; ++i) tick();
        top_->rst = 0;
        top_->eval();
        tick();
    }
    ~Harness() { close(); }

    void configure(int alpha_w, int w0, int s0, int min_var, int d2, int t, int min_area) {
        check_open();
        top_->cfg_alpha_w = alpha_w;
        top_->cfg_w0 = w0;
        top_->cfg_s0 = s0;
        top_->cfg_min_var = min_var;
        top_->cfg_d2 = d2;
        top_->cfg_t = t;
        top_->cfg_min_area = min_area;
        top_->eval();
    }

    // One frame. gray: (H, W) uint8, C-contiguous. dx, dy: Q15.8 register values. Returns
    // (mask (H, W) uint8, boxes (n, 5) int32 [x0, y0, x1, y1, area], cycles, proto_err, overflow, n_labels).
    // gap_permille: the share (per mille) of cycles on which the source holds pix_valid low (a pseudo-random
    // xorshift sequence seeded by gap_seed), to exercise the valid/ready handshake; 0 = a pixel every cycle.
    py::tuple run_frame(py::array_t<uint8_t, py::array::c_style | py::array::forcecast> gray, int dx, int dy,
                        bool bypass, bool init, int64_t max_cycles, int gap_permille, uint32_t gap_seed) {
        check_open();
        if (gray.ndim() != 2 || gray.shape(0) != kH || gray.shape(1) != kW)
            throw std::invalid_argument("run_frame: expected a (" + std::to_string(kH) + ", " + std::to_string(kW) +
                                        ") uint8 frame");
        if (top_->busy) throw std::runtime_error("run_frame: core still busy from the previous frame");
        const uint8_t* px = gray.data();
        py::array_t<uint8_t> mask({kH, kW});
        uint8_t* mk = mask.mutable_data();
        std::vector<int32_t> boxes;
        int64_t cycles = 0;
        int64_t mask_n = 0;
        bool done = false;
        {
            py::gil_scoped_release release;
            const int64_t n_px = static_cast<int64_t>(kW) * kH;
            int64_t idx = 0;
            // raster position of pixel idx, kept as counters (a division per clock costs more than the
            // rest of the harness's per-cycle work)
            int64_t row = 0;
            int col = 0;
            top_->frm_dx = static_cast<uint32_t>(dx) & 0xFFFFFFu;
            top_->frm_dy = static_cast<uint32_t>(dy) & 0xFFFFFFu;
            top_->frm_bypass = bypass;
            top_->frm_init = init;
            uint32_t wr[kWords];
            uint32_t rng = gap_seed | 1u;
            const uint32_t bank_mask = (1u << kPixW) - 1u;
            stats_ = MemStats{};
            // the core's side of the handshakes in the previous cycle (the monitor's state)
            bool ar_wait = false, w_wait = false;
            uint32_t ar_wait_addr = 0, w_wait_addr = 0;
            uint32_t w_wait_data[kWords] = {};
            while (!done && cycles < max_cycles) {
                // clock low: drive the inputs for the next rising edge
                bool gap = false;
                if (gap_permille > 0) gap = static_cast<int>(xorshift(rng) % 1000u) < gap_permille;
                const bool valid = idx < n_px && !gap;
                top_->pix_valid = valid;
                if (valid) {
                    top_->pix_data = px[idx];
                    top_->pix_sof = idx == 0;
                    // eol_fault_row_: this row's end-of-line flag is moved one pixel early (a protocol error)
                    top_->pix_eol = row == eol_fault_row_ ? col == kW - 2 : col == kW - 1;
                } else {
                    top_->pix_sof = 0;
                    top_->pix_eol = 0;
                }
                // the memory's side: stalls, then the oldest response once its latency has passed
                bool ar_rdy = true, w_rdy = true, r_hold = false;
                if (stall_thr_ != 0) {
                    ar_rdy = xorshift(mem_rng_) >= stall_thr_;
                    r_hold = xorshift(mem_rng_) < stall_thr_;
                    w_rdy = xorshift(mem_rng_) >= stall_thr_;
                }
                const bool r_due = resp_n_ > 0 && resp_[resp_head_].due <= cycles;
                const bool r_valid = r_due && !r_hold;
                top_->mem_ar_ready = ar_rdy;
                top_->mem_w_ready = w_rdy;
                top_->mem_r_valid = r_valid;
                if (r_valid) set_port(top_->mem_r_data, resp_[resp_head_].data.data());
                top_->eval();
                if (cycles > 0) dump();
                const bool accept = valid && top_->pix_ready;
                const bool ar_valid = top_->mem_ar_valid, w_valid = top_->mem_w_valid;
                const uint32_t ar_addr = top_->mem_ar_addr, w_addr = top_->mem_w_addr;
                if (w_valid) get_port(top_->mem_w_data, wr);
                // monitor: a valid not yet accepted stays, with the same address and data
                if (ar_wait && (!ar_valid || ar_addr != ar_wait_addr))
                    throw_later("memory port: a read request was withdrawn or changed before it was accepted");
                if (w_wait && (!w_valid || w_addr != w_wait_addr ||
                               !std::equal(wr, wr + kWords, w_wait_data)))
                    throw_later("memory port: a write was withdrawn or changed before it was accepted");
                const bool ar_fire = ar_valid && ar_rdy;
                const bool w_fire = w_valid && w_rdy;
                const bool r_fire = r_valid && top_->mem_r_ready;
                ar_wait = ar_valid && !ar_rdy;
                ar_wait_addr = ar_addr;
                w_wait = w_valid && !w_rdy;
                w_wait_addr = w_addr;
                if (w_wait) std::copy(wr, wr + kWords, w_wait_data);
                stats_.ar_stall += ar_wait;
                stats_.w_stall += w_wait;
                stats_.r_withheld += r_due && r_hold;
                stats_.r_backpressure += r_valid && !top_->mem_r_ready;
                stats_.rq_level_max = std::max<int64_t>(stats_.rq_level_max, top_->mem_rq_level);
                stats_.wr_credits_max = std::max<int64_t>(stats_.wr_credits_max, top_->mem_wr_credits);
                // rising edge
                top_->clk = 1;
                top_->eval();
                ctx_->timeInc(1);
                dump();
                if (accept) {
                    ++idx;
                    if (++col == kW) {
                        col = 0;
                        ++row;
                    }
                }
                if (r_fire) {
                    resp_head_ = (resp_head_ + 1) % kRespRing;
                    --resp_n_;
                }
                if (ar_fire) {
                    if (resp_n_ == kRespRing) throw_later("memory model: more than 8192 reads in flight");
                    Resp& q = resp_[(resp_head_ + resp_n_) % kRespRing];
                    const uint32_t* src = word_ptr(ar_addr, bank_mask);
                    std::copy(src, src + kWords, q.data.begin());
                    q.due = cycles + mem_latency_;
                    ++resp_n_;
                    ++stats_.reads;
                    stats_.reads_in_flight_max = std::max<int64_t>(stats_.reads_in_flight_max, resp_n_);
                }
                if (w_fire) {
                    last_wr_bank_ = static_cast<int>((w_addr >> kPixW) & 1u);
                    uint32_t* dst = word_ptr(w_addr, bank_mask);
                    for (int i = 0; i < kWords; ++i) dst[i] = wr[i];
                    ++stats_.writes;
                }
                ++cycles;
                if (top_->mask_valid) {
                    if (mask_n < n_px) mk[mask_n] = top_->mask_bit;
                    ++mask_n;
                }
                if (top_->box_valid) {
                    boxes.push_back(top_->box_x0);
                    boxes.push_back(top_->box_y0);
                    boxes.push_back(top_->box_x1);
                    boxes.push_back(top_->box_y1);
                    boxes.push_back(static_cast<int32_t>(top_->box_area));
                }
                if (top_->frame_done) done = true;
                // falling edge: evaluated together with the next cycle's inputs (one eval per half period)
                top_->clk = 0;
                ctx_->timeInc(1);
                if (!error_.empty()) break;
            }
            top_->eval();
            dump();
            // one more clock: the core leaves its running state on the cycle after frame_done
            top_->pix_valid = 0;
            top_->pix_sof = 0;
            top_->mem_ar_ready = 0;
            top_->mem_r_valid = 0;
            top_->mem_w_ready = 0;
            top_->eval();
            if (done && error_.empty()) {
                // frame_done promises that every read has returned and every write was accepted
                if (resp_n_ != 0 || top_->mem_ar_valid || top_->mem_w_valid)
                    throw_later("memory port: frame_done with memory traffic outstanding (" +
                                std::to_string(resp_n_) + " reads in flight, read request " +
                                std::to_string(static_cast<int>(top_->mem_ar_valid)) + ", write " +
                                std::to_string(static_cast<int>(top_->mem_w_valid)) + ")");
                top_->clk = 1;
                top_->eval();
                ctx_->timeInc(1);
                dump();
                ++cycles;
                top_->clk = 0;
                top_->eval();
                ctx_->timeInc(1);
                dump();
            }
        }
        if (!error_.empty()) {
            const std::string e = error_;
            error_.clear();
            throw std::runtime_error("run_frame: " + e);
        }
        eol_fault_row_ = -1;
        if (!done)
            throw std::runtime_error("run_frame: the core did not finish the frame within " +
                                     std::to_string(max_cycles) + " cycles");
        if (mask_n != static_cast<int64_t>(kW) * kH)
            throw std::runtime_error("run_frame: expected " + std::to_string(kW * kH) + " mask pixels, found " +
                                     std::to_string(mask_n));
        total_cycles_ += cycles;
        const py::ssize_t nb = static_cast<py::ssize_t>(boxes.size() / 5);
        py::array_t<int32_t> out({nb, static_cast<py::ssize_t>(5)});
        for (size_t i = 0; i < boxes.size(); ++i) out.mutable_data()[i] = boxes[i];
        return py::make_tuple(mask, out, cycles, static_cast<bool>(top_->proto_err),
                              static_cast<bool>(top_->overflow), static_cast<int>(top_->n_labels));
    }

    // Counters of the last frame's memory traffic: transfers, stall cycles seen by the core, peak occupancies.
    py::dict mem_stats() const {
        py::dict d;
        d["reads"] = stats_.reads;
        d["writes"] = stats_.writes;
        d["ar_stall_cycles"] = stats_.ar_stall;
        d["w_stall_cycles"] = stats_.w_stall;
        d["r_withheld_cycles"] = stats_.r_withheld;
        d["r_backpressure_cycles"] = stats_.r_backpressure;
        d["read_queue_max"] = stats_.rq_level_max;
        d["write_credits_max"] = stats_.wr_credits_max;
        d["reads_in_flight_max"] = stats_.reads_in_flight_max;
        d["latency"] = mem_latency_;
        d["stall"] = static_cast<double>(stall_thr_) / 4294967296.0;
        return d;
    }

    // The next frame only: move the end-of-line flag of row `row` one pixel early (exercises proto_err).
    void set_eol_fault(int row) {
        check_open();
        eol_fault_row_ = row;
    }

    // The GMM model the last frame wrote to the external memory: (H, W, K, 3) uint16, [..., 0] weight Q1.15,
    // [..., 1] mean Q8.8, [..., 2] variance Q12.4.
    py::array_t<uint16_t> model() const {
        check_open();
        if (last_wr_bank_ < 0) throw std::runtime_error("model: no frame has been written yet");
        py::array_t<uint16_t> out({kH, kW, kK, 3});
        uint16_t* o = out.mutable_data();
        const uint32_t* base = mem_.data() + static_cast<size_t>(last_wr_bank_) * kW * kH * kWords;
        for (int64_t i = 0; i < static_cast<int64_t>(kW) * kH; ++i) {
            const uint32_t* wd = base + i * kWords;
            for (int f = 0; f < 3 * kK; ++f) {  // field f (16 bits) of the word: k = f / 3, quantity f % 3
                const int bit = 16 * f;
                o[i * 3 * kK + f] = static_cast<uint16_t>(wd[bit / 32] >> (bit % 32));
            }
        }
        return out;
    }

    void trace_open(const std::string& path) {
        check_open();
#ifdef UAVTB_TRACE
        trace_close();
        tfp_ = std::make_unique<TraceFile>();
        top_->trace(tfp_.get(), 99);
        tfp_->open(path.c_str());
#else
        (void)path;
        throw std::runtime_error("trace_open: this build has no tracing compiled in (build with trace=True)");
#endif
    }
    void trace_close() {
#ifdef UAVTB_TRACE
        if (tfp_) {
            tfp_->close();
            tfp_.reset();
        }
#endif
    }
    void close() {
        if (!top_) return;
        trace_close();
        top_->final();
        top_.reset();
        ctx_.reset();
    }
    int64_t total_cycles() const { return total_cycles_; }
    static bool has_trace() {
#ifdef UAVTB_TRACE
        return true;
#else
        return false;
#endif
    }

private:
    void check_open() const {
        if (!top_) throw std::runtime_error("Harness: already closed");
    }
    void tick() {
        top_->clk = 1;
        top_->eval();
        ctx_->timeInc(1);
        top_->clk = 0;
        top_->eval();
        ctx_->timeInc(1);
    }
    // errors found with the GIL released are raised after the loop
    void throw_later(const std::string& what) {
        if (error_.empty()) error_ = what;
    }
    static void v_mask(uint32_t& v) { v &= (1u << (kWordBits % 32)) - 1u; }
    void dump() {
#ifdef UAVTB_TRACE
        if (tfp_) tfp_->dump(ctx_->time());
#endif
    }
    uint32_t* word_ptr(uint32_t addr, uint32_t bank_mask) {
        const uint32_t bank = (addr >> kPixW) & 1u;
        const uint32_t i = addr & bank_mask;
        if (i >= static_cast<uint32_t>(kW * kH)) throw std::runtime_error("memory address out of range");
        return mem_.data() + (static_cast<size_t>(bank) * kW * kH + i) * kWords;
    }

    std::unique_ptr<VerilatedContext> ctx_;
    std::unique_ptr<Vuavmod_core> top_;
#ifdef UAVTB_TRACE
    std::unique_ptr<TraceFile> tfp_;
#endif
    struct Resp {
        int64_t due = 0;
        std::array<uint32_t, kWords> data{};
    };
    struct MemStats {
        int64_t reads = 0, writes = 0, ar_stall = 0, w_stall = 0, r_withheld = 0, r_backpressure = 0;
        int64_t rq_level_max = 0, wr_credits_max = 0, reads_in_flight_max = 0;
    };
    std::vector<uint32_t> mem_;
    std::vector<Resp> resp_;
    size_t resp_head_ = 0;
    size_t resp_n_ = 0;
    int mem_latency_ = 1;
    uint32_t stall_thr_ = 0;
    uint32_t mem_rng_ = 1;
    MemStats stats_;
    std::string error_;
    int64_t total_cycles_ = 0;
    int64_t eol_fault_row_ = -1;
    int last_wr_bank_ = -1;
};

}  // namespace

PYBIND11_MODULE(UAVTB_MODNAME, m) {
    m.doc() = "Verilated uavmod_core with an external GMM memory model";
    m.attr("W") = kW;
    m.attr("H") = kH;
    m.attr("K") = kK;
    py::class_<Harness>(m, "Harness")
        .def(py::init<uint32_t, int, double, uint32_t>(), py::arg("power_up_seed") = 0u, py::arg("mem_latency") = 1,
             py::arg("mem_stall") = 0.0, py::arg("mem_seed") = 1u)
        .def("mem_stats", &Harness::mem_stats)
        .def("configure", &Harness::configure)
        .def("run_frame", &Harness::run_frame)
        .def("set_eol_fault", &Harness::set_eol_fault)
        .def("model", &Harness::model)
        .def("trace_open", &Harness::trace_open)
        .def("trace_close", &Harness::trace_close)
        .def("close", &Harness::close)
        .def_property_readonly("total_cycles", &Harness::total_cycles)
        .def_static("has_trace", &Harness::has_trace);
}
