/*
 * Checks of the arrays a host passes to the get/set functions, included by both status shims
 * (status_shim.c, status_shim3.c), so every function is static.  pythonfmu's wrappers read the
 * arrays and convert every string to a Python str without a check: a NULL array crashed the
 * host, and a value that is not UTF-8 (FMI 2.0 and 3.0 strings are UTF-8) left a Python error
 * set that made the instance fail fatally.  The shims refuse such a call with an error instead.
 */
#ifndef WMR_FMI_STRINGS_H
#define WMR_FMI_STRINGS_H

#include <stddef.h>
#include <stdio.h>

/* Offset of the first byte of text that is not well-formed UTF-8 (Unicode 15, table 3-7: what
   Python's strict decoder accepts: no overlong forms, no surrogates, nothing above U+10FFFF);
   -1 if it all is. */
static long utf8_bad_offset(const char *text) {
    const unsigned char *p = (const unsigned char *)text;
    long i = 0;
    while (p[i]) {
        unsigned char c = p[i], lo = 0x80, hi = 0xBF;
        int n;
        if (c < 0x80) { i++; continue; }
        if (c >= 0xC2 && c <= 0xDF) n = 1;
        else if (c >= 0xE0 && c <= 0xEF) { n = 2; if (c == 0xE0) lo = 0xA0; if (c == 0xED) hi = 0x9F; }
        else if (c >= 0xF0 && c <= 0xF4) { n = 3; if (c == 0xF0) lo = 0x90; if (c == 0xF4) hi = 0x8F; }
        else return i;
        /* a NUL ends the checks: it is below every continuation byte */
        if (p[i + 1] < lo || p[i + 1] > hi) return i;
        for (int k = 2; k <= n; k++)
            if ((p[i + k] & 0xC0) != 0x80) return i;
        i += n + 1;
    }
    return -1;
}

/* 1, with the reason in msg, when n value references or values come as a NULL array. */
static int arrays_refused(const char *call, size_t n_refs, const void *refs, size_t n_vals, const void *vals,
                          char *msg, size_t size) {
    if (n_refs && !refs) {
        snprintf(msg, size, "%s: %zu value references in a NULL array", call, n_refs);
        return 1;
    }
    if (n_vals && !vals) {
        snprintf(msg, size, "%s: %zu values in a NULL array", call, n_vals);
        return 1;
    }
    return 0;
}

/* 1, with the reason in msg, when one of n strings is a NULL pointer or not UTF-8. */
static int strings_refused(const char *call, const char *const v[], size_t n, char *msg, size_t size) {
    for (size_t i = 0; i < n; i++) {
        long at;
        if (!v[i]) {
            snprintf(msg, size, "%s: value %zu is a NULL pointer, not a string", call, i);
            return 1;
        }
        at = utf8_bad_offset(v[i]);
        if (at >= 0) {
            snprintf(msg, size, "%s: value %zu is not UTF-8 (byte %ld is 0x%02x); FMI strings are UTF-8",
                     call, i, at, (unsigned)(unsigned char)v[i][at]);
            return 1;
        }
    }
    return 0;
}

#endif
