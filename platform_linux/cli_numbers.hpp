// Numeric command-line options take plain decimal numbers only: CLI11 reads
// numbers with the C library, which also takes "0x10" (16), "inf", "nan" and
// values that overflow to infinity.  strict_numbers() adds a check to every
// numeric option of a program (its option groups included).
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>

namespace camtrack::platform {

/// A plain, finite decimal number: an optional sign, digits, an optional
/// fraction and exponent.  false for hexadecimal, inf, nan, overflow.
inline bool plain_decimal(const std::string& t, double* out = nullptr) {
    // scanned by hand: GCC 12's std::regex trips -Wmaybe-uninitialized in the sanitizer build
    const auto digit = [&](std::size_t k) { return k < t.size() && t[k] >= '0' && t[k] <= '9'; };
    std::size_t i = 0, digits = 0;
    if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
    for (; digit(i); ++i) ++digits;
    if (i < t.size() && t[i] == '.')
        for (++i; digit(i); ++i) ++digits;
    if (digits == 0) return false;
    if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
        ++i;
        if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
        if (!digit(i)) return false;
        while (digit(i)) ++i;
    }
    if (i != t.size()) return false;
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    if (!end || *end != '\0' || !std::isfinite(v)) return false;
    if (out) *out = v;
    return true;
}

/// Check every numeric option (CLI11 type INT, UINT, FLOAT, NUMBER, with or without a check) of `app`
/// and of its option groups, except those named in `except` (e.g. a CAN id,
/// conventionally written in hex).
inline void strict_numbers(CLI::App& app, const std::set<std::string>& except = {}) {
    // the type name is INT, UINT, FLOAT or NUMBER, followed by ":..." when a check is attached
    const auto numeric = [](const std::string& type) {
        for (const char* k : {"INT", "UINT", "FLOAT", "NUMBER"}) {
            const std::string key = k;
            if (type.compare(0, key.size(), key) == 0 && (type.size() == key.size() || type[key.size()] == ':'))
                return true;
        }
        return false;
    };
    for (CLI::Option* o : app.get_options([](const CLI::Option*) { return true; })) {
        if (!numeric(o->get_type_name()) || except.count(o->get_name())) continue;
        o->check(CLI::Validator(
            [](std::string& s) -> std::string {
                return plain_decimal(s) ? std::string()
                                        : "'" + s +
                                              "' is not a plain decimal number (hexadecimal, inf, nan and "
                                              "overflow are refused)";
            },
            "DECIMAL"));
    }
    for (CLI::App* g : app.get_subcommands([](CLI::App*) { return true; })) strict_numbers(*g, except);
}

}  // namespace camtrack::platform
