/* nmea.c - NMEA 0183 GGA/RMC parser; see nmea.h. */
#include "nmea.h"

#include <string.h>

#define NMEA_MAX_FIELDS 20u
#define MINUTE_FRAC_DIGITS 7u       /* minutes kept in 1e-7 minute units (SPEC: up to 7 decimals) */
#define MINUTE_UNITS_PER_MIN 10000000ul
#define E7_PER_DEG 10000000l
#define NMEA_QUALITY_DEAD_RECKONING 6u /* GGA quality 6: estimated, not a GPS fix */

void nmea_init(nmea_parser_t *p)
{
    memset(p, 0, sizeof(*p));
}

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return -1;
}

/* Unsigned decimal "123.45" into value * 10^decimals (truncating extra digits). False for
 * a field that is not such a number or whose scaled value does not fit in 32 bits. */
static bool parse_fixed(const char *s, uint8_t decimals, uint32_t *out)
{
    uint32_t v = 0;
    uint8_t frac = 0;
    bool dot = false;
    bool any = false;
    for (; *s != '\0'; s++) {
        if (*s == '.') {
            if (dot) {
                return false;
            }
            dot = true;
            continue;
        }
        if (*s < '0' || *s > '9') {
            return false;
        }
        if (dot && frac >= decimals) {
            continue;
        }
        if (v > 400000000ul) {
            return false;
        }
        v = v * 10u + (uint32_t)(*s - '0');
        any = true;
        if (dot) {
            frac++;
        }
    }
    while (frac < decimals) {
        if (v > UINT32_MAX / 10u) {
            return false; /* would wrap modulo 2^32 into a small, plausible value */
        }
        v *= 10u;
        frac++;
    }
    *out = v;
    return any;
}

static bool parse_signed_fixed(const char *s, uint8_t decimals, int32_t *out)
{
    bool neg = false;
    uint32_t v = 0;
    if (*s == '-') {
        neg = true;
        s++;
    }
    if (!parse_fixed(s, decimals, &v) || v > 0x7FFFFFFFul) {
        return false;
    }
    *out = neg ? -(int32_t)v : (int32_t)v;
    return true;
}

bool nmea_parse_coord(const char *value, char hemisphere, int32_t *out_e7)
{
    const char *dot = strchr(value, '.');
    size_t int_len = (dot != NULL) ? (size_t)(dot - value) : strlen(value);
    uint32_t deg = 0;
    uint32_t minutes = 0;
    if (int_len < 3u || int_len > 5u) {
        return false;
    }
    for (size_t i = 0; i < int_len - 2u; i++) {
        if (value[i] < '0' || value[i] > '9') {
            return false;
        }
        deg = deg * 10u + (uint32_t)(value[i] - '0');
    }
    if (!parse_fixed(value + int_len - 2u, MINUTE_FRAC_DIGITS, &minutes) || minutes >= 60ul * MINUTE_UNITS_PER_MIN) {
        return false;
    }
    bool is_lat = (hemisphere == 'N' || hemisphere == 'S');
    if (!is_lat && hemisphere != 'E' && hemisphere != 'W') {
        return false;
    }
    if (deg > (is_lat ? 90u : 180u)) {
        return false;
    }
    /* 1e-7 minute = 1e-7/60 deg; round half up (SPEC "GPS fix"). */
    int32_t e7 = (int32_t)deg * E7_PER_DEG + (int32_t)((minutes + 30ul) / 60ul);
    if (e7 > (is_lat ? 90l : 180l) * E7_PER_DEG) {
        return false;
    }
    *out_e7 = (hemisphere == 'S' || hemisphere == 'W') ? -e7 : e7;
    return true;
}

/* "hhmmss.sss" (exactly six digits before the optional fraction) into ms since midnight. */
static bool parse_time(const char *s, uint32_t *out_ms)
{
    uint32_t v = 0;
    const char *dot = strchr(s, '.');
    size_t int_len = (dot != NULL) ? (size_t)(dot - s) : strlen(s);
    if (int_len != 6u || !parse_fixed(s, 3u, &v)) {
        return false;
    }
    uint32_t ms = v % 1000u;
    uint32_t hhmmss = v / 1000u;
    uint32_t hh = hhmmss / 10000u;
    uint32_t mm = (hhmmss / 100u) % 100u;
    uint32_t ss = hhmmss % 100u;
    if (hh > 23u || mm > 59u || ss > 60u) {
        return false;
    }
    *out_ms = ((hh * 60u + mm) * 60u + ss) * 1000u + ms;
    return true;
}

static uint8_t split_fields(char *body, char **fields)
{
    uint8_t n = 0;
    fields[n++] = body;
    for (char *c = body; *c != '\0'; c++) {
        if (*c == ',') {
            *c = '\0';
            if (n >= NMEA_MAX_FIELDS) {
                return 0u;
            }
            fields[n++] = c + 1;
        }
    }
    return n;
}

static bool parse_position(char **f, uint8_t lat_idx, int32_t *lat_e7, int32_t *lon_e7)
{
    return f[lat_idx + 1u][1] == '\0' && f[lat_idx + 3u][1] == '\0' &&
           nmea_parse_coord(f[lat_idx], f[lat_idx + 1u][0], lat_e7) &&
           (f[lat_idx + 1u][0] == 'N' || f[lat_idx + 1u][0] == 'S') &&
           nmea_parse_coord(f[lat_idx + 2u], f[lat_idx + 3u][0], lon_e7) &&
           (f[lat_idx + 3u][0] == 'E' || f[lat_idx + 3u][0] == 'W');
}

/* $xxGGA,time,lat,N,lon,E,quality,sats,hdop,alt,M,geoid,M,age,station */
static nmea_result_t apply_gga(nmea_fix_t *fix, char **f, uint8_t n)
{
    uint32_t quality = 0;
    uint32_t sats = 0;
    uint32_t hdop = 0;
    uint32_t t_ms = 0;
    int32_t alt_mm = 0;
    int32_t lat = 0;
    int32_t lon = 0;
    if (n < 10u || !parse_fixed(f[6], 0u, &quality) || quality > 9u) {
        return NMEA_ERR_FORMAT;
    }
    if (quality == 0u || quality == NMEA_QUALITY_DEAD_RECKONING) {
        /* No fix (a dead-reckoned position is no GPS fix), but the receiver's clock may
         * already be right. */
        fix->valid = false;
        fix->fix_quality = (uint8_t)quality;
        if (parse_time(f[1], &t_ms)) {
            fix->time_of_day_ms = t_ms;
        }
        return NMEA_GGA;
    }
    /* An empty altitude is a 2D fix: the position is good, its altitude unknown. */
    bool have_alt = f[9][0] != '\0';
    if (!parse_time(f[1], &t_ms) || !parse_position(f, 2u, &lat, &lon) || !parse_fixed(f[7], 0u, &sats) ||
        sats > 99u || !parse_fixed(f[8], 2u, &hdop) || hdop > 0xFFFFu ||
        (have_alt && !parse_signed_fixed(f[9], 3u, &alt_mm))) {
        return NMEA_ERR_FORMAT;
    }
    fix->valid = true;
    fix->have_position = true;
    fix->have_alt = have_alt;
    fix->lat_e7 = lat;
    fix->lon_e7 = lon;
    fix->alt_msl_mm = alt_mm;
    fix->alt_time_ms = t_ms;
    fix->time_of_day_ms = t_ms;
    fix->fix_quality = (uint8_t)quality;
    fix->satellites = (uint8_t)sats;
    fix->hdop_x100 = (uint16_t)hdop;
    fix->updates++;
    return NMEA_GGA;
}

/* $xxRMC,time,status,lat,N,lon,E,speed_kn,course,ddmmyy,magvar,E[,mode] */
static nmea_result_t apply_rmc(nmea_fix_t *fix, char **f, uint8_t n)
{
    uint32_t t_ms = 0;
    uint32_t date = 0;
    int32_t lat = 0;
    int32_t lon = 0;
    if (n < 10u || f[2][1] != '\0' || (f[2][0] != 'A' && f[2][0] != 'V')) {
        return NMEA_ERR_FORMAT;
    }
    /* NMEA 2.3+ mode indicator: 'E' estimated (dead reckoning) and 'N' not valid are no
     * GPS fix even with status 'A' (u-blox reports dead reckoning as A + E). */
    bool no_fix_mode = n > 12u && (f[12][0] == 'E' || f[12][0] == 'N') && f[12][1] == '\0';
    if (f[2][0] == 'V' || no_fix_mode) {
        fix->valid = false;
        if (parse_time(f[1], &t_ms)) {
            fix->time_of_day_ms = t_ms;
        }
        return NMEA_RMC;
    }
    if (!parse_time(f[1], &t_ms) || !parse_position(f, 3u, &lat, &lon) || strlen(f[9]) != 6u ||
        !parse_fixed(f[9], 0u, &date)) {
        return NMEA_ERR_FORMAT;
    }
    /* The position moves to time t_ms: the GGA altitude goes with it only if that GGA is of
     * the same epoch or the one before (age mod one day, so midnight is no jump). */
    if (fix->have_alt && (t_ms + NMEA_MS_PER_DAY - fix->alt_time_ms) % NMEA_MS_PER_DAY > NMEA_ALT_MAX_AGE_MS) {
        fix->have_alt = false;
    }
    fix->valid = true;
    fix->have_position = true;
    fix->lat_e7 = lat;
    fix->lon_e7 = lon;
    fix->time_of_day_ms = t_ms;
    fix->date_ddmmyy = date;
    fix->updates++;
    return NMEA_RMC;
}

/* line holds "$....*HH" without CR/LF. */
static nmea_result_t finish_line(nmea_parser_t *p)
{
    char *fields[NMEA_MAX_FIELDS];
    p->line[p->len] = '\0';
    char *star = strrchr(p->line, '*');
    if (star == NULL || star[1] == '\0' || star[2] == '\0' || star[3] != '\0') {
        p->n_bad_checksum++;
        return NMEA_ERR_CHECKSUM;
    }
    int hi = hex_value(star[1]);
    int lo = hex_value(star[2]);
    uint8_t sum = 0;
    for (const char *c = p->line + 1; c < star; c++) {
        sum ^= (uint8_t)*c;
    }
    if (hi < 0 || lo < 0 || sum != (uint8_t)((hi << 4) | lo)) {
        p->n_bad_checksum++;
        return NMEA_ERR_CHECKSUM;
    }
    *star = '\0';
    p->n_sentences++;
    uint8_t n = split_fields(p->line + 1, fields);
    if (n == 0u || strlen(fields[0]) != 5u) {
        p->n_bad_format++;
        return NMEA_ERR_FORMAT;
    }
    nmea_result_t r = NMEA_OTHER;
    if (strcmp(fields[0] + 2, "GGA") == 0) {
        r = apply_gga(&p->fix, fields, n);
    } else if (strcmp(fields[0] + 2, "RMC") == 0) {
        r = apply_rmc(&p->fix, fields, n);
    }
    if (r == NMEA_ERR_FORMAT) {
        p->n_bad_format++;
    }
    return r;
}

nmea_result_t nmea_feed(nmea_parser_t *p, uint8_t byte)
{
    if (byte == (uint8_t)'$') {
        /* A new sentence always wins: resync after truncated or garbled lines. */
        p->in_sentence = true;
        p->overlong = false;
        p->garbage = false;
        p->len = 0u;
        p->line[p->len++] = '$';
        return NMEA_NONE;
    }
    if (!p->in_sentence) {
        return NMEA_NONE;
    }
    if (byte == (uint8_t)'\r') {
        return NMEA_NONE;
    }
    if (byte == (uint8_t)'\n') {
        p->in_sentence = false;
        if (p->overlong) {
            p->n_overlong++;
            return NMEA_ERR_OVERLONG;
        }
        if (p->garbage) {
            p->n_garbage++;
            return NMEA_ERR_GARBAGE;
        }
        return finish_line(p);
    }
    if (byte < 0x20u || byte > 0x7Eu) {
        p->garbage = true;
        return NMEA_NONE;
    }
    /* Room for CR LF is part of the 82-character budget. */
    if (p->len >= NMEA_MAX_LINE - 2u) {
        p->overlong = true;
        return NMEA_NONE;
    }
    p->line[p->len++] = (char)byte;
    return NMEA_NONE;
}
