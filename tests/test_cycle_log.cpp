// The real-time logging path (platform_linux/cycle_log.hpp): the SPSC ring
// the control thread pushes into, and CycleLog, which drains it to CSV.
//
// The slow-drain test needs no hook in CycleLog: the log "file" is a FIFO
// whose reader does not read.  CycleLog's drain thread then blocks in write()
// once the pipe (shrunk to one page with F_SETPIPE_SZ) and its stdio buffer
// are full, so only a bounded number of records can leave the ring, and
// pushing kCapacity + kExtra records must drop at least kExtra - that bound,
// whatever the scheduling.  The same test shows that push() does not wait for
// a drainer that is stuck in I/O.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cycle_log.hpp"

using namespace camtrack;
using camtrack::platform::CycleLog;
using camtrack::platform::SpscRing;

namespace {

/// A scratch directory, removed with everything in it.
struct TempDir {
    std::string path;
    TempDir() {
        const char* base = std::getenv("TMPDIR");
        std::string t = std::string(base && *base ? base : "/tmp") + "/camtrack-cyclelog-XXXXXX";
        std::vector<char> buf(t.begin(), t.end());
        buf.push_back('\0');
        REQUIRE(::mkdtemp(buf.data()) != nullptr);
        path = buf.data();
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    std::string file(const char* name) const { return path + "/" + name; }
};

/// Record i of a test run: every field derived from i, so that a line tells which record it is.
CycleRecord record(std::uint64_t i) {
    CycleRecord r;
    r.cycle = i;
    r.t_ns = i * 4000000ull;
    r.state = ControllerState::Tracking;
    r.fault = FaultCode::None;
    for (int j = 0; j < kJoints; ++j) {
        r.q_cmd[j] = 0.001 * static_cast<double>(i % 1000) + 0.1 * j;
        r.dq[j] = 2e-6 * j;
        r.q_fb[j] = -0.5 + 0.01 * j;
    }
    r.p_est = Vec3(1.5, -0.25, 0.75);
    r.v_est = Vec3(0.1, 0.2, -0.3);
    r.flags = static_cast<std::uint16_t>(i & 0x3F);
    r.step_ns = static_cast<std::uint32_t>(1000 + i % 7);
    r.cycle_ns = static_cast<std::uint32_t>(20000 + i % 11);
    return r;
}

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) out.push_back(item);
    return out;
}

std::vector<std::string> lines_of(const std::string& text) { return split(text, '\n'); }

std::string read_file(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

constexpr std::size_t kColumns = 7 + 3 * kJoints + 6;  // cycle..cycle_ns, q_cmd, dq, q_fb, p, v

/// Checks the CSV text of a log: the header, then data lines whose cycle column
/// increases strictly (records in push order), each with every column; an
/// optional "# N records dropped" line at the end.  Returns the cycles seen.
std::vector<std::uint64_t> check_csv(const std::string& text, std::uint64_t* dropped_line = nullptr) {
    const std::vector<std::string> lines = lines_of(text);
    REQUIRE(!lines.empty());
    const std::vector<std::string> head = split(lines[0], ',');
    REQUIRE(head.size() == kColumns);
    CHECK(head[0] == "cycle");
    CHECK(head[6] == "cycle_ns");
    CHECK(head[7] == "q_cmd1");
    CHECK(head[kColumns - 1] == "v_z");
    std::vector<std::uint64_t> cycles;
    bool bad_columns = false, bad_order = false;
    for (std::size_t n = 1; n < lines.size(); ++n) {
        const std::string& l = lines[n];
        if (!l.empty() && l[0] == '#') {
            REQUIRE(n == lines.size() - 1);  // only as the last line
            REQUIRE(dropped_line != nullptr);
            unsigned long long d = 0;
            REQUIRE(std::sscanf(l.c_str(), "# %llu records dropped", &d) == 1);
            *dropped_line = d;
            continue;
        }
        const std::vector<std::string> f = split(l, ',');
        if (f.size() != kColumns) bad_columns = true;
        const std::uint64_t c = std::stoull(f.at(0));
        if (!cycles.empty() && c <= cycles.back()) bad_order = true;
        cycles.push_back(c);
    }
    CHECK_FALSE(bad_columns);
    CHECK_FALSE(bad_order);
    return cycles;
}

/// The end of the slow-drain test: read the FIFO to EOF in a thread while
/// CycleLog::close() drains what is left (its drain thread may be blocked in
/// write() on the full pipe until then), then close the reader.  The destructor
/// does it too, so that a failed REQUIRE does not leave close() waiting forever.
struct FifoDrain {
    int fd;
    CycleLog& log;
    bool done = false;
    std::string finish() {
        std::string text;
        if (done) return text;
        done = true;
        const int fl = ::fcntl(fd, F_GETFL);
        (void)::fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
        std::thread reader([this, &text] {
            char buf[65536];
            for (;;) {
                const ssize_t n = ::read(fd, buf, sizeof buf);
                if (n > 0)
                    text.append(buf, static_cast<std::size_t>(n));
                else if (n == 0 || errno != EINTR)
                    break;
            }
        });
        log.close();  // drains everything that was accepted, closes the writer end: EOF
        reader.join();
        ::close(fd);
        return text;
    }
    ~FifoDrain() { (void)finish(); }
};

}  // namespace

// ------------------------------------------------------------------ SpscRing

TEST_CASE("SpscRing: FIFO order, empty pop leaves the output alone", "[cycle_log][ring]") {
    SpscRing<int, 8> ring;
    STATIC_REQUIRE(SpscRing<int, 8>::capacity() == 8);
    int v = -1;
    CHECK_FALSE(ring.pop(v));
    CHECK(v == -1);
    for (int i = 0; i < 5; ++i) REQUIRE(ring.push(i));
    for (int i = 0; i < 5; ++i) {
        REQUIRE(ring.pop(v));
        CHECK(v == i);
    }
    v = 99;
    CHECK_FALSE(ring.pop(v));
    CHECK(v == 99);
}

TEST_CASE("SpscRing: a full ring refuses, keeps its contents, and push returns at once", "[cycle_log][ring]") {
    SpscRing<std::uint32_t, 16> ring;
    for (std::uint32_t i = 0; i < 16; ++i) REQUIRE(ring.push(100 + i));
    // 1000 pushes into the full ring: every one refused, nothing stored or overwritten
    int refused = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < 1000; ++k) refused += ring.push(7) ? 0 : 1;
    const auto t1 = std::chrono::steady_clock::now();
    CHECK(refused == 1000);
    // informational only: the code path is a load, a compare and a return
    INFO("1000 pushes into a full ring took " << std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0).count()
                                              << " us");
    std::uint32_t v = 0;
    std::size_t count = 0;
    while (ring.pop(v)) {
        CHECK(v == 100 + count);
        ++count;
    }
    CHECK(count == 16);  // exactly the capacity, the refused values are not there
    // room again after a pop
    REQUIRE(ring.push(1));
    REQUIRE(ring.pop(v));
    CHECK(v == 1);
}

TEST_CASE("SpscRing: random push/pop sequences wrap around like a bounded queue", "[cycle_log][ring]") {
    SpscRing<std::uint64_t, 8> ring;
    std::deque<std::uint64_t> model;
    std::mt19937_64 rng(20240611);
    std::uint64_t next = 0;
    std::size_t refused = 0, popped = 0;
    for (int op = 0; op < 100000; ++op) {
        if (rng() % 2 == 0) {
            const bool ok = ring.push(next);
            REQUIRE(ok == (model.size() < 8));
            if (ok)
                model.push_back(next);
            else
                ++refused;
            ++next;
        } else {
            std::uint64_t v = 0;
            const bool ok = ring.pop(v);
            REQUIRE(ok == !model.empty());
            if (ok) {
                REQUIRE(v == model.front());
                model.pop_front();
                ++popped;
            }
        }
    }
    CHECK(refused > 0);    // the sequence did hit the full ring, many times over
    CHECK(popped > 1000);  // and wrapped around the 8 slots many times
}

TEST_CASE("SpscRing: a producer and a consumer thread move 1,000,000 items in order", "[cycle_log][ring][threads]") {
    struct Item {
        std::uint64_t seq;
        std::uint64_t value;
        std::uint64_t check;  ///< seq ^ value: a torn or stale slot would not match
    };
    constexpr std::uint64_t kItems = 1000000;
    constexpr std::uint64_t kSeed = 0x5eed5eedULL;
    auto ring = std::make_unique<SpscRing<Item, 1024>>();

    std::uint64_t producer_full = 0;
    std::thread producer([&] {
        std::mt19937_64 rng(kSeed);
        for (std::uint64_t i = 0; i < kItems; ++i) {
            const std::uint64_t v = rng();
            const Item it{i, v, i ^ v};
            while (!ring->push(it)) {
                ++producer_full;
                std::this_thread::yield();
            }
        }
    });

    std::mt19937_64 rng(kSeed);
    std::uint64_t received = 0, out_of_order = 0, corrupt = 0;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    Item it{};
    while (received < kItems && std::chrono::steady_clock::now() < give_up) {
        if (!ring->pop(it)) {
            std::this_thread::yield();
            continue;
        }
        const std::uint64_t v = rng();
        if (it.seq != received) ++out_of_order;
        if (it.value != v || it.check != (it.seq ^ it.value)) ++corrupt;
        ++received;
    }
    producer.join();
    CHECK(received == kItems);
    CHECK(out_of_order == 0);
    CHECK(corrupt == 0);
    CHECK_FALSE(ring->pop(it));  // nothing extra
    INFO("the producer found the ring full " << producer_full << " times");
    SUCCEED();
}

// ------------------------------------------------------------------ CycleLog

TEST_CASE("CycleLog: N pushed records are N CSV lines after the header", "[cycle_log][log]") {
    TempDir dir;
    const std::string path = dir.file("cycles.csv");
    constexpr std::uint64_t kN = 3000;  // below kCapacity: nothing can be dropped
    STATIC_REQUIRE(kN < CycleLog::kCapacity);
    auto log = std::make_unique<CycleLog>();
    std::string err;
    REQUIRE(log->open(path, err));
    CHECK(err.empty());
    for (std::uint64_t i = 0; i < kN; ++i) REQUIRE(log->push(record(i)));
    log->close();
    CHECK(log->written() == kN);
    CHECK(log->dropped() == 0);

    const std::string text = read_file(path);
    REQUIRE(!text.empty());
    CHECK(text.back() == '\n');
    std::uint64_t dropped_line = 0;
    const std::vector<std::uint64_t> cycles = check_csv(text, &dropped_line);
    CHECK(dropped_line == 0);  // no "# dropped" line
    REQUIRE(cycles.size() == kN);
    for (std::uint64_t i = 0; i < kN; ++i) REQUIRE(cycles[i] == i);

    // one line in full: the values of record 1234 as written
    const std::vector<std::string> l = split(lines_of(text).at(1 + 1234), ',');
    REQUIRE(l.size() == kColumns);
    const CycleRecord r = record(1234);
    CHECK(l[0] == "1234");
    CHECK(std::stod(l[1]) == Approx(static_cast<double>(r.t_ns) * 1e-9).margin(1e-6));
    CHECK(l[2] == std::to_string(static_cast<int>(ControllerState::Tracking)));
    CHECK(l[3] == "0");
    CHECK(l[4] == std::to_string(r.flags));
    CHECK(l[5] == std::to_string(r.step_ns));
    CHECK(l[6] == std::to_string(r.cycle_ns));
    const auto col = [&l](int c) { return std::stod(l.at(static_cast<std::size_t>(c))); };
    for (int j = 0; j < kJoints; ++j) {
        CHECK(col(7 + j) == Approx(r.q_cmd[j]).margin(1e-7));
        CHECK(col(7 + kJoints + j) == Approx(r.dq[j]).margin(1e-7));
        CHECK(col(7 + 2 * kJoints + j) == Approx(r.q_fb[j]).margin(1e-7));
    }
    CHECK(std::stod(l[7 + 3 * kJoints]) == Approx(1.5).margin(1e-6));
    CHECK(std::stod(l[kColumns - 1]) == Approx(-0.3).margin(1e-5));
}

TEST_CASE("CycleLog: the destructor drains and closes, a second close is harmless", "[cycle_log][log]") {
    TempDir dir;
    const std::string path = dir.file("cycles.csv");
    {
        auto log = std::make_unique<CycleLog>();
        std::string err;
        REQUIRE(log->open(path, err));
        for (std::uint64_t i = 0; i < 100; ++i) REQUIRE(log->push(record(i)));
    }  // ~CycleLog
    CHECK(check_csv(read_file(path)).size() == 100);

    auto log = std::make_unique<CycleLog>();
    std::string err;
    REQUIRE(log->open(dir.file("again.csv"), err));
    REQUIRE(log->push(record(0)));
    log->close();
    log->close();
    CHECK(log->written() == 1);
}

TEST_CASE("CycleLog: not opened, push is a no-op, and open fails with a message naming the path", "[cycle_log][log]") {
    auto log = std::make_unique<CycleLog>();
    for (int i = 0; i < 10000; ++i) REQUIRE(log->push(record(static_cast<std::uint64_t>(i))));  // logging off: accepted
    CHECK(log->dropped() == 0);
    CHECK(log->written() == 0);
    log->close();  // nothing to close

    TempDir dir;
    const std::string path = dir.file("no/such/dir/cycles.csv");
    std::string err;
    CHECK_FALSE(log->open(path, err));
    CHECK(err.find(path) != std::string::npos);
    CHECK(log->push(record(1)));
}

TEST_CASE("CycleLog: with a stuck drain, push drops and counts instead of waiting", "[cycle_log][log][threads]") {
    TempDir dir;
    const std::string path = dir.file("cycles.fifo");
    REQUIRE(::mkfifo(path.c_str(), 0600) == 0);
    // The reader end first, non-blocking, so that CycleLog's fopen(path, "w") does not wait for a reader.
    const int rd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    REQUIRE(rd >= 0);
    // The smallest pipe (one page); the default (16 pages) only makes the bound below looser.
    (void)::fcntl(rd, F_SETPIPE_SZ, 4096);
    const int pipe_bytes = ::fcntl(rd, F_GETPIPE_SZ);
    REQUIRE(pipe_bytes > 0);

    auto log = std::make_unique<CycleLog>();
    std::string err;
    REQUIRE(log->open(path, err));
    FifoDrain drain{rd, *log};  // also unblocks the drain thread if a REQUIRE below throws

    // 1. Fill the ring: it starts empty, so all kCapacity pushes are taken.
    constexpr std::uint64_t kCap = CycleLog::kCapacity;
    std::uint64_t i = 0;
    for (; i < kCap; ++i) REQUIRE(log->push(record(i)));

    // 2. Wait until the drain thread (it wakes every 20 ms) has filled the pipe: it is then
    //    blocked in write(), or about to be once its stdio buffer is full too.  (The bound
    //    in 3. holds whatever the drainer is doing; this only makes the pushes in 3. meet a
    //    drainer that is stuck in I/O.)
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    int queued = 0, last = -1;
    auto last_change = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < give_up) {
        REQUIRE(::ioctl(rd, FIONREAD, &queued) == 0);
        if (queued >= pipe_bytes) break;
        const auto now = std::chrono::steady_clock::now();
        if (queued != last) {
            last = queued;
            last_change = now;
        } else if (queued > 0 && now - last_change > std::chrono::milliseconds(300)) {
            break;  // no progress: stuck
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    INFO("the drainer left " << queued << " bytes in the pipe");

    // 3. Push kExtra more.  The drainer has taken at most `bound` records out of the ring
    //    (what fits in the pipe and a stdio buffer of up to 64 KiB, at the shortest line
    //    length of these records, plus the one being formatted); every other push must be
    //    refused and counted, and none of them may wait for the stuck drainer.
    constexpr std::uint64_t kExtra = 1000;
    const std::size_t min_line = 150;  // the records above print as ~250 characters
    const std::uint64_t bound = (static_cast<std::uint64_t>(pipe_bytes) + 65536) / min_line + 2;
    REQUIRE(bound < kExtra);
    std::uint64_t refused = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (std::uint64_t k = 0; k < kExtra; ++k, ++i) refused += log->push(record(i)) ? 0u : 1u;
    const auto t1 = std::chrono::steady_clock::now();
    INFO("pipe " << pipe_bytes << " bytes, " << refused << " of " << kExtra << " pushes refused in "
                 << std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0).count() << " us");
    CHECK(refused >= kExtra - bound);
    CHECK(log->dropped() == refused);  // every refusal counted, nothing else
    const std::uint64_t pushed = i;

    // 4. Unblock: read the FIFO to its end while close() drains the rest.
    const std::string text = drain.finish();

    CHECK(log->written() + log->dropped() == pushed);
    CHECK(log->dropped() == refused);
    std::uint64_t dropped_line = 0;
    const std::vector<std::uint64_t> cycles = check_csv(text, &dropped_line);
    CHECK(cycles.size() == log->written());
    CHECK(dropped_line == log->dropped());  // "# N records dropped (ring full)" at the end
    // what was accepted before the ring was full: the first kCapacity records, all there
    REQUIRE(cycles.size() >= kCap);
    for (std::uint64_t c = 0; c < kCap; ++c) REQUIRE(cycles[c] == c);
}

// close() then open() again: open() clears the stop flag that close() set, so
// the new drain thread writes what is pushed afterwards (it once drained once
// and exited, and later records were neither written nor counted as dropped).
TEST_CASE("CycleLog: a log opened again after close() writes what is pushed", "[cycle_log][log][reopen]") {
    TempDir dir;
    auto log = std::make_unique<CycleLog>();
    std::string err;
    REQUIRE(log->open(dir.file("first.csv"), err));
    REQUIRE(log->push(record(0)));
    log->close();
    REQUIRE(log->open(dir.file("second.csv"), err));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the new drain thread is running (or gone)
    for (std::uint64_t i = 0; i < 10; ++i) REQUIRE(log->push(record(i)));
    log->close();
    CHECK(check_csv(read_file(dir.file("second.csv"))).size() == 10);
}
