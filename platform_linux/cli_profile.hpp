// The --profile option of every program that speaks to the drive bus: one
// name set, one help text (config::select_profile applies it).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

namespace camtrack::platform {

inline const char* const kProfileHelp =
    "drive bus protocol: camtrack (camtrack's own, docs/protocol.md) or cia402 (default: bus.profile from the "
    "configuration, else camtrack; camtrack-v1 is taken as camtrack's old name)";
inline CLI::Option* add_profile_option(CLI::App& app, std::string& profile) {
    return app.add_option("--profile", profile, kProfileHelp)
        ->check(CLI::IsMember({"camtrack", "camtrack-v1", "cia402"}));
}

}  // namespace camtrack::platform
