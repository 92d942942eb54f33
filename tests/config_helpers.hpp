// Helpers of the configuration tests (test_config.cpp, test_config_urdf.cpp):
// the test data directory, a text that must fail to load and its messages, a
// text that must load.
#pragma once

#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "config/app_config.hpp"

namespace camtrack::config_test {

using namespace camtrack::config;

const std::string kData = CAMTRACK_TEST_DATA_DIR;

/// Load text that must fail; returns the messages.
inline std::vector<std::string> errors_of(const std::string& yaml, const std::string& base_dir = "") {
    AppConfig cfg;
    cfg.rt_priority = 12;  // sentinel: a failed load leaves `out` alone
    std::vector<std::string> errors;
    CHECK_FALSE(load_config_string(yaml, "test.yaml", base_dir, cfg, errors));
    CHECK(cfg.rt_priority == 12);
    CHECK_FALSE(errors.empty());
    return errors;
}

/// The one message that starts with `key` + ": "; fails unless exactly one does.
inline std::string message_for(const std::vector<std::string>& errors, const std::string& key) {
    std::string found;
    int n = 0;
    for (const auto& e : errors)
        if (e.rfind(key + ": ", 0) == 0) found = e, ++n;
    INFO("errors:\n" << Catch::Detail::stringify(errors));
    CHECK(n == 1);
    return found;
}

inline AppConfig load_ok(const std::string& yaml, const std::string& base_dir = "") {
    AppConfig cfg;
    std::vector<std::string> errors;
    const bool ok = load_config_string(yaml, "test.yaml", base_dir, cfg, errors);
    INFO(Catch::Detail::stringify(errors));
    REQUIRE(ok);
    REQUIRE(errors.empty());
    return cfg;
}

}  // namespace camtrack::config_test
