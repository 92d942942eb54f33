// Both drive buses side by side, for a program that picks the profile from
// its configuration: it owns one DriveBuses (statically or on its stack) and
// hands of(profile) to Follower::configure().
#pragma once

#include "camtrack/camtrack_bus.hpp"
#include "camtrack/cia402_bus.hpp"

namespace camtrack {

struct DriveBuses {
    CamtrackBus camtrack;
    Cia402Bus cia402;
    /// The bus of profile p (camtrack's own for an unknown value: its
    /// configure() then refuses the profile).
    DriveBus& of(BusProfile p) {
        if (p == BusProfile::Cia402) return cia402;
        return camtrack;
    }
};

}  // namespace camtrack
