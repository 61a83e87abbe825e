#include "boot_app.h"

#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/wdt.h>
#include <stdint.h>

#include "boot_layout.h"

/* CRC-16/CCITT-FALSE (poly 0x1021, MSB first, init 0xFFFF: the protocol's CRC and
 * Python's binascii.crc_hqx), a byte at a time from a table built in SRAM at
 * boot (0.8 ms), since the check delays every start of the application: 22
 * cycles a byte against 44 for avr-libc's bitwise step (29 ms instead of 53 for a
 * 19 KB image, measured under simavr: boot_harness logs the application's start). */
static uint16_t table[256];

static void build_table(void)
{
    for (uint16_t i = 0; i < 256u; i++) {
        uint16_t c = (uint16_t)(i << 8);
        for (uint8_t k = 0; k < 8u; k++)
            c = (c & 0x8000u) ? (uint16_t)((c << 1) ^ 0x1021u) : (uint16_t)(c << 1);
        table[i] = c;
    }
}

/* The next flash byte at RAMPZ:Z, moving on (ELPM Z+ carries into RAMPZ). */
static inline uint8_t next_byte(uint16_t *z)
{
    uint8_t b;
    __asm__ __volatile__("elpm %0, Z+" : "=r"(b), "+z"(*z));
    return b;
}

static uint16_t crc_of_app(uint32_t len)
{
    uint16_t c = 0xFFFFu;
    uint16_t z = 0;
    RAMPZ = 0;
    while (len) {
        uint16_t n = len > 256u ? 256u : (uint16_t)len; /* a page per watchdog feed */
        len -= n;
        wdt_reset();
        do
            c = (uint16_t)(c << 8) ^ table[(uint8_t)(c >> 8) ^ next_byte(&z)];
        while (--n);
    }
    return c;
}

bool boot_app_valid(void)
{
    uint32_t len = pgm_read_dword_far(HS_APP_RECORD);
    uint16_t crc = pgm_read_word_far(HS_APP_RECORD + 4u);
    if (pgm_read_word_far(HS_APP_RECORD + 6u) != HS_APP_MAGIC || len == 0 || len > HS_APP_MAX)
        return false;
    build_table();
    return crc_of_app(len) == crc;
}

bool boot_app_checked(void)
{
    const volatile uint8_t *w = (const volatile uint8_t *)HS_BOOT_CHECKED_ADDR;
    if (pgm_read_word_far(HS_APP_RECORD + 6u) != HS_APP_MAGIC)
        return false;
    for (uint8_t i = 0; i < 8u; i++)
        if (w[i] != pgm_read_byte_far(HS_APP_RECORD + i))
            return false;
    return true;
}

void boot_app_mark(bool checked)
{
    volatile uint8_t *w = (volatile uint8_t *)HS_BOOT_CHECKED_ADDR;
    for (uint8_t i = 0; i < 8u; i++)
        w[i] = checked ? pgm_read_byte_far(HS_APP_RECORD + i) : 0u;
}

void boot_app_start(void)
{
    RAMPZ = 0; /* as after a reset: the check's ELPMs leave it set */
    __asm__ __volatile__("jmp 0");
    __builtin_unreachable();
}
