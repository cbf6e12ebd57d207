/*
 * nmea.h - byte-at-a-time NMEA 0183 parser for the flying gateway's GPS (GGA, RMC).
 *
 * Robust against a noisy UART: a '$' always starts a new sentence (resync), lines must
 * carry a valid "*HH" checksum, lines longer than NMEA_MAX_LINE are dropped whole, and
 * non-printable bytes spoil the current line. Positions are kept in 1e-7 degrees with
 * integer math only (no floats on the AVR).
 */
#ifndef NMEA_H
#define NMEA_H

#include <stdbool.h>
#include <stdint.h>

#define NMEA_MAX_LINE 82u /* NMEA 0183: at most 82 characters including "$" and CR LF */
/* An RMC position keeps the last GGA altitude only if that GGA is at most this much older
 * (one epoch at 1 Hz: receivers that print RMC before GGA move the position first). */
#define NMEA_ALT_MAX_AGE_MS 1000ul
#define NMEA_MS_PER_DAY 86400000ul

typedef enum {
    NMEA_NONE = 0,        /* byte consumed, no complete sentence yet */
    NMEA_GGA = 1,         /* a valid GGA updated the fix */
    NMEA_RMC = 2,         /* a valid RMC updated the fix */
    NMEA_OTHER = 3,       /* a valid sentence of another type, ignored */
    NMEA_ERR_CHECKSUM = 4,/* checksum missing or wrong */
    NMEA_ERR_OVERLONG = 5,/* line longer than NMEA_MAX_LINE */
    NMEA_ERR_FORMAT = 6,  /* checksum fine but a field did not parse */
    NMEA_ERR_GARBAGE = 7, /* non-printable byte inside a sentence */
} nmea_result_t;

typedef struct {
    bool valid;             /* last GGA had a fix quality (1..5, 7, 8; not 0, not 6 = dead
                             * reckoning) / last RMC had status 'A' and a mode that is not
                             * 'E' (estimated) or 'N'; the flgw also clears it once stale */
    bool have_position;     /* lat/lon hold a parsed position */
    int32_t lat_e7;         /* latitude, 1e-7 degrees, north positive */
    int32_t lon_e7;         /* longitude, 1e-7 degrees, east positive */
    bool have_alt;          /* alt_msl_mm belongs to the current position: from a fixed GGA
                             * with an altitude field, and cleared by a 2D-fix GGA (empty
                             * altitude) or by an RMC position more than NMEA_ALT_MAX_AGE_MS
                             * after that GGA */
    int32_t alt_msl_mm;     /* altitude above mean sea level, millimetres */
    uint32_t alt_time_ms;   /* UTC time of day of the GGA that gave alt_msl_mm */
    uint32_t time_of_day_ms;/* UTC time of the last sentence with a time, ms since midnight */
    uint8_t fix_quality;    /* GGA quality: 0 none, 1 GPS, 2 DGPS, ... */
    uint8_t satellites;     /* GGA satellites in use */
    uint16_t hdop_x100;     /* GGA horizontal dilution, x100 */
    uint32_t date_ddmmyy;   /* RMC date as the integer ddmmyy, 0 if unknown */
    uint32_t updates;       /* count of valid GGA/RMC sentences applied */
} nmea_fix_t;

typedef struct {
    char line[NMEA_MAX_LINE + 1u];
    uint8_t len;
    bool in_sentence;
    bool overlong;
    bool garbage;
    nmea_fix_t fix;
    uint16_t n_sentences;   /* valid sentences of any type */
    uint16_t n_bad_checksum;
    uint16_t n_overlong;
    uint16_t n_bad_format;
    uint16_t n_garbage;
} nmea_parser_t;

void nmea_init(nmea_parser_t *p);
nmea_result_t nmea_feed(nmea_parser_t *p, uint8_t byte);

/* Parse "ddmm.mmmm"/"dddmm.mmmm" plus hemisphere into 1e-7 degrees (rounded to nearest).
 * Exposed for tests. */
bool nmea_parse_coord(const char *value, char hemisphere, int32_t *out_e7);

#endif /* NMEA_H */
