// Numeric command-line options take plain decimal numbers only: CLI11 reads
// numbers with the C library, which also takes "0x10" (16), "inf", "nan" and
// values that overflow to infinity.  strict_numbers() adds a check to every
// numeric option of a program (its option groups included); exit_status() maps
// a parse error to the programs' exit status.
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

/// `n` plain decimal numbers separated by commas ("0,-1.75,1.6"), into out[0..n-1].
/// false for any other count, an empty item, a trailing comma, or an item that
/// plain_decimal() refuses.
inline bool parse_decimal_list(const std::string& s, double* out, int n) {
    int i = 0;
    std::size_t from = 0;
    while (from <= s.size()) {
        const std::size_t comma = s.find(',', from);
        const std::string item = s.substr(from, comma == std::string::npos ? std::string::npos : comma - from);
        if (i >= n || !plain_decimal(item, &out[i])) return false;
        ++i;
        if (comma == std::string::npos) break;
        from = comma + 1;
    }
    return i == n;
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

/// CLI11's parse error as every camtrack program's exit status: --help and
/// --version print to stdout and give 0, a usage error prints to stderr and
/// gives 2 (CLI11's own codes, 105 to 109, are not used).
inline int exit_status(const CLI::App& app, const CLI::ParseError& e) { return app.exit(e) == 0 ? 0 : 2; }

}  // namespace camtrack::platform
