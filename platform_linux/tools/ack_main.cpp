// camtrack-ack: an operator's (or cell PLC's) acknowledge or stop, sent as the
// protocol's OPERATOR_CMD frame (CRC-8 and alive counter, docs/protocol.md).
//
// A fault of the follower is latched: only an acknowledge restarts it (after
// resetting the drives' faults), and start-up then re-reads the positions.
// `--stop` asks for a controlled stop that stays a stop until acknowledged.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "camtrack/protocol.hpp"
#include "cli_numbers.hpp"
#include "socketcan.hpp"

using namespace camtrack;

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-ack: send the operator's acknowledge (or stop) to camtrack-follower as an OPERATOR_CMD "
        "frame (id 0x302 by default, DLC 4, CRC-8 and alive counter as in docs/protocol.md)"};
    std::string iface = "vcan0";
    bool stop = false;
    unsigned counter = 0;
    std::uint32_t id = proto::Ids{}.operator_cmd;
    app.add_option("--can", iface, "CAN interface")->capture_default_str();
    app.add_flag("--stop", stop, "send a stop (controlled stop, latched until acknowledged) instead of an acknowledge");
    app.add_option("--counter", counter,
                   "alive counter 0..15 (the follower refuses a repeat of the last one it accepted: send a new "
                   "value each time, e.g. the previous + 1)")
        ->check(CLI::Range(0u, 15u))
        ->capture_default_str();
    app.add_option("--id", id, "identifier of OPERATOR_CMD (can.ids.operator_cmd of the configuration)")
        ->check(CLI::Range(0u, 0x7FFu))
        ->capture_default_str();
    app.set_version_flag("--version", std::string("camtrack-ack ") + CAMTRACK_VERSION);
    platform::strict_numbers(app, {"--id"});  // (a CAN id may be written in hex)
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return platform::exit_status(app, e);
    }

    proto::Ids ids;
    ids.operator_cmd = id;
    proto::OperatorCommand cmd;
    cmd.action = stop ? proto::OperatorAction::Stop : proto::OperatorAction::Acknowledge;
    hal::CanFrame f;
    if (proto::encode_operator_cmd(ids, cmd, static_cast<std::uint8_t>(counter), f) != proto::EncodeResult::Ok) {
        std::fprintf(stderr, "camtrack-ack: cannot encode the frame\n");
        return 1;
    }
    platform::SocketCanBus bus;
    std::string err;
    if (platform::SocketCanBus::open(iface.c_str(), nullptr, 0, bus, err) != 0) {
        std::fprintf(stderr, "camtrack-ack: %s\n", err.c_str());
        return 1;
    }
    const hal::IoResult r = bus.send(f);
    if (r != hal::IoResult::Ok) {
        std::fprintf(stderr, "camtrack-ack: send on %s failed: %s\n", iface.c_str(), platform::to_string(r));
        return 1;
    }
    std::printf("%03X#", static_cast<unsigned>(f.id));
    for (int i = 0; i < f.len; ++i) std::printf("%02X", f.data[i]);
    std::printf("  (%s, counter %u, sent on %s)\n", stop ? "stop" : "acknowledge", counter, iface.c_str());
    return 0;
}
