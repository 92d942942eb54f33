// The alive-counter checker (AliveCounterCheck, firmware/src/protocol.cpp):
// accepted, repeated, skipped and out-of-window counters, wraparound, the
// window, reset and resync, and the stream of each decoded message.
#include <catch2/catch.hpp>

#include <cstdint>
#include <vector>

#include "camtrack/protocol.hpp"
#include "protocol_samples.hpp"

using namespace camtrack;
using namespace camtrack::proto;
using namespace camtrack::test;

TEST_CASE("alive counter: accepted, repeated, skipped, wraparound, reset", "[protocol][alive]") {
    AliveCounterCheck a;
    CHECK(a.check(0, 9).status == AliveStatus::Accepted);  // first frame: any value
    CHECK(a.check(0, 10).status == AliveStatus::Accepted);
    CHECK(a.check(0, 10).status == AliveStatus::Repeated);
    CHECK(a.check(0, 11).status == AliveStatus::Accepted);  // repeat stored nothing

    AliveResult r = a.check(0, 14);
    CHECK(r.status == AliveStatus::Skipped);
    CHECK(r.missed == 2);
    CHECK(a.check(0, 15).status == AliveStatus::Accepted);  // the skipped frame was accepted
    r = a.check(0, 0);
    CHECK(r.status == AliveStatus::Accepted);  // 15 -> 0 wraps
    CHECK(r.missed == 0);
    r = a.check(0, 15);
    CHECK(r.status == AliveStatus::OutOfWindow);  // a step back (a replay): rejected, not a gap of 14
    CHECK(r.missed == 0);
    r = a.check(0, 2);
    CHECK(r.status == AliveStatus::Skipped);  // 0 -> 2: the step back stored nothing; 1 missing
    CHECK(r.missed == 1);
    r = a.check(0, 1);
    CHECK(r.status == AliveStatus::OutOfWindow);  // the lost frame arriving late (reordered): rejected
    CHECK(a.check(0, 15).status == AliveStatus::OutOfWindow);
    r = a.check(0, 1);  // 2 -> 1 stored nothing either; 2 -> 1 is still behind
    CHECK(r.status == AliveStatus::OutOfWindow);
    r = a.check(0, 3);
    CHECK(r.status == AliveStatus::Accepted);
    r = a.check(0, 1);  // 3 -> 1 wraps across 15: still behind
    CHECK(r.status == AliveStatus::OutOfWindow);
    a.check(0, 14);  // 3 -> 14 is 11 ahead: outside the default window of 5
    CHECK(a.classify(0, 4).status == AliveStatus::Accepted);

    // Streams are independent.
    CHECK(a.check(5, 1).status == AliveStatus::Accepted);
    CHECK(a.check(5, 1).status == AliveStatus::Repeated);
    CHECK(a.check(0, 4).status == AliveStatus::Accepted);

    a.reset(0);
    CHECK(a.check(0, 2).status == AliveStatus::Accepted);
    CHECK(a.check(5, 1).status == AliveStatus::Repeated);
    a.reset();
    CHECK(a.check(5, 1).status == AliveStatus::Accepted);
    CHECK(a.check(0, 2).status == AliveStatus::Accepted);

    // Invalid input is rejected and stores nothing.
    CHECK(a.check(kStreams, 0).status == AliveStatus::Repeated);
    CHECK(a.check(0, 16).status == AliveStatus::Repeated);
    CHECK(a.check(0, 3).status == AliveStatus::Accepted);
}

TEST_CASE("alive counter window: steps 1 .. max_step accepted, every other step refused and never stored",
          "[protocol][alive]") {
    for (std::uint8_t w = 1; w <= AliveCounterCheck::kMaxMaxStep; ++w) {
        for (std::uint8_t last = 0; last < 16; ++last) {
            for (std::uint8_t step = 0; step < 16; ++step) {
                AliveCounterCheck a;
                a.set_max_step(w);
                REQUIRE(a.max_step() == w);
                a.check(3, last);
                const auto c = static_cast<std::uint8_t>((last + step) % 16);
                const AliveResult r = a.check(3, c);
                INFO("window " << int(w) << " last " << int(last) << " step " << int(step));
                if (step == 0) {
                    CHECK(r.status == AliveStatus::Repeated);
                } else if (step == 1) {
                    CHECK(r.status == AliveStatus::Accepted);
                } else if (step <= w) {
                    CHECK(r.status == AliveStatus::Skipped);
                    CHECK(int(r.missed) == step - 1);
                } else {
                    CHECK(r.status == AliveStatus::OutOfWindow);
                }
                // a refused frame leaves the stream where it was: last + 1 is still the next one
                if (r.status == AliveStatus::Repeated || r.status == AliveStatus::OutOfWindow)
                    CHECK(a.classify(3, static_cast<std::uint8_t>((last + 1) % 16)).status == AliveStatus::Accepted);
            }
        }
    }
    AliveCounterCheck a;
    a.set_max_step(0);
    CHECK(a.max_step() == 1);
    a.set_max_step(200);
    CHECK(a.max_step() == AliveCounterCheck::kMaxMaxStep);
    // classify() stores nothing; reset(stream) resynchronises a stream after its timeout
    a.check(4, 7);
    CHECK(a.classify(4, 9).status == AliveStatus::Skipped);
    CHECK(a.classify(4, 9).status == AliveStatus::Skipped);
    CHECK(a.synchronised(4));
    a.reset(4);
    CHECK_FALSE(a.synchronised(4));
    CHECK(a.check(4, 2).status == AliveStatus::Accepted);
    // resync after a timeout: the next frame is taken whatever its step, the gap counted
    a.resync(4);
    AliveResult g = a.check(4, 12);  // 2 -> 12: beyond the window, but after a timeout
    CHECK(g.status == AliveStatus::Skipped);
    CHECK(g.missed == 9);
    CHECK(a.check(4, 12).status == AliveStatus::Repeated);    // and the window is back
    CHECK(a.check(4, 5).status == AliveStatus::OutOfWindow);  // 12 -> 5: 9 ahead, beyond the window of 8
    a.resync(4);
    CHECK(a.check(4, 13).status == AliveStatus::Accepted);  // step 1: nothing lost
    a.resync(4);
    g = a.check(4, 13);  // the same counter after a silence: 15 frames lost
    CHECK(g.status == AliveStatus::Skipped);
    CHECK(g.missed == 15);
}

TEST_CASE("alive counter streams of decoded messages", "[protocol][alive]") {
    std::vector<std::size_t> seen;
    for (const Message& m : samples()) seen.push_back(stream_of(m));
    CHECK(seen == std::vector<std::size_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13});

    // A leader sample: A and B carry the same counter, each checked on its own stream.
    AliveCounterCheck a;
    Message la;
    la.kind = Kind::LeaderA;
    Message lb;
    lb.kind = Kind::LeaderB;
    for (std::uint8_t c = 0; c < 20; ++c) {
        la.counter = lb.counter = static_cast<std::uint8_t>(c % 16);
        CHECK(a.check(la).status == AliveStatus::Accepted);
        CHECK(a.check(lb).status == AliveStatus::Accepted);
    }
    Message bad;
    bad.kind = Kind::DriveFeedback;
    bad.feedback.drive = 6;
    CHECK(stream_of(bad) == kStreams);
    CHECK(a.check(bad).status == AliveStatus::Repeated);
}
