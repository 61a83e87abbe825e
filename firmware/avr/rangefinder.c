/* VL53L1X driver: the register protocol of ST's ultra-lite driver (STSW-IMG009)
 * and datasheet DocID031281, written as a state machine over the polled TWI.
 *
 * Bring-up, as ST's driver does it: wait for FIRMWARE__SYSTEM_STATUS bit 0
 * (booted), check the model id, write the default configuration (0x2D..0x87),
 * range once and discard it (the VHV calibration), write the two VHV registers,
 * then set a 50 ms timing budget in long distance mode and a 50 ms
 * inter-measurement period, and start continuous ranging. Each measurement:
 * poll GPIO__TIO_HV_STATUS for data ready, read RESULT__RANGE_STATUS and the
 * crosstalk-corrected range, clear the interrupt, report. Any missing ACK is
 * NO_ANSWER and the bring-up starts over; a wrong id is BAD_ID. The device's
 * range status is reported as it was read and mapped to HS_RANGE_STATUS_*:
 * a failed range is never sent as a distance. */
#include "rangefinder.h"

#include <avr/pgmspace.h>

#include "hs_proto.h"
#include "twi.h"

#define REG_VHV_LOOP_BOUND 0x0008u
#define REG_VHV_INIT 0x000Bu
#define REG_CONFIG_FIRST 0x002Du
#define REG_RANGE_A 0x005Eu        /* RANGE_CONFIG__TIMEOUT_MACROP_A_HI */
#define REG_RANGE_B 0x0061u        /* RANGE_CONFIG__TIMEOUT_MACROP_B_HI */
#define REG_INTERMEASUREMENT 0x006Cu
#define REG_TIO_HV_STATUS 0x0031u  /* bit 0: data ready (active high, as 0x30 is configured) */
#define REG_INTERRUPT_CLEAR 0x0086u
#define REG_MODE_START 0x0087u     /* 0x40 ranging, 0x00 stopped */
#define REG_RANGE_STATUS 0x0089u
#define REG_RANGE_MM 0x0096u       /* RESULT__FINAL_CROSSTALK_CORRECTED_RANGE_MM_SD0, big-endian */
#define REG_OSC_CALIBRATE 0x00DEu
#define REG_SYSTEM_STATUS 0x00E5u  /* FIRMWARE__SYSTEM_STATUS: bit 0 booted */
#define REG_MODEL_ID 0x010Fu       /* 0xEA, then module type 0xCC */

#define BUDGET_50MS_A 0x00ADu      /* long distance mode, 50 ms (ST driver's table) */
#define BUDGET_50MS_B 0x00C6u
#define READY_POLL_MS 2u
#define READY_EARLY_MS 10u         /* poll data ready from this long before it is due (a poll takes ~7 steps of 1 ms) */
#define READY_TIMEOUT_MS 200u      /* no data ready this long: the sensor stopped ranging */
#define BOOT_TRIES 20u             /* x READY_POLL_MS */

/* RESULT__RANGE_STATUS & 0x1F: the codes the VL53L1X reports (ST driver's table) */
#define DEV_VALID 9u
#define DEV_SIGMA_FAIL 6u
#define DEV_SIGNAL_FAIL 4u
#define DEV_PHASE_FAIL 5u

/* ST's default configuration, registers 0x2D..0x87 (2V8 I/O: 0x2E, 0x2F = 1;
 * interrupt active high: 0x30 = 0x01; long distance mode). */
static const uint8_t default_config[] PROGMEM = {
    0x00, 0x01, 0x01, 0x01, 0x02, 0x00, 0x02, 0x08, 0x00, 0x08, 0x10, 0x01, 0x01, 0x00, 0x00, 0x00,
    0x00, 0xff, 0x00, 0x0f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x20, 0x0b, 0x00, 0x00, 0x02, 0x0a, 0x21,
    0x00, 0x00, 0x05, 0x00, 0x00, 0x00, 0x00, 0xc8, 0x00, 0x00, 0x38, 0xff, 0x01, 0x00, 0x08, 0x00,
    0x00, 0x01, 0xdb, 0x0f, 0x01, 0xf1, 0x0d, 0x01, 0x68, 0x00, 0x80, 0x08, 0xb8, 0x00, 0x00, 0x00,
    0x00, 0x0f, 0x89, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x0f, 0x0d, 0x0e, 0x0e, 0x00,
    0x00, 0x02, 0xc7, 0xff, 0x9b, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00,
};
#define CONFIG_LEN ((uint8_t)sizeof default_config)
#define CONFIG_CHUNK 10u

typedef enum {
    S_WAIT_BOOT, S_BOOT, S_ID, S_CONFIG, S_CAL_START, S_CAL_READY, S_CAL_CLEAR, S_CAL_STOP,
    S_VHV_BOUND, S_VHV_INIT, S_BUDGET_A, S_BUDGET_B, S_OSC, S_PERIOD, S_START,
    S_WAIT, S_READY, S_STATUS, S_RANGE, S_CLEAR
} state_t;

static uint8_t state;       /* state_t */
static uint8_t wait_ms;     /* before the next transaction */
static uint8_t tries;
static uint8_t config_at;   /* bytes of the default configuration written */
static uint16_t since_ms;   /* since the last measurement (or the start of ranging) */
static uint16_t absent_ms;  /* since the last NO_ANSWER report */
static uint8_t rx[4];
static uint8_t device_status;
static uint8_t count;
static bool seen;           /* the sensor has answered since power-up */
static bool in_flight;

void rangefinder_init(void)
{
    twi_init();
    state = S_WAIT_BOOT;
    wait_ms = 2; /* the sensor boots within 1.2 ms of its supply */
}

/* A register transaction: 16-bit index, then `n` data bytes (write) or a read of `rlen`. */
static void reg(uint16_t index, const uint8_t *data, uint8_t n, uint8_t rlen)
{
    uint8_t w[TWI_MAX_WRITE];
    w[0] = (uint8_t)(index >> 8);
    w[1] = (uint8_t)index;
    for (uint8_t i = 0; i < n; i++)
        w[2u + i] = data[i];
    in_flight = twi_start(RANGEFINDER_ADDR, w, (uint8_t)(2u + n), rx, rlen);
}

static void write8(uint16_t index, uint8_t v) { reg(index, &v, 1, 0); }

static void write16(uint16_t index, uint16_t v)
{
    uint8_t d[2] = {(uint8_t)(v >> 8), (uint8_t)v};
    reg(index, d, 2, 0);
}

static void report(hs_bridge_t *b, uint8_t status, uint8_t dev, uint16_t mm)
{
    hs_bridge_report_range(b, ++count, status, dev, mm);
}

static uint8_t range_status(uint8_t dev)
{
    if (dev == DEV_VALID)
        return HS_RANGE_STATUS_OK;
    if (dev == DEV_SIGMA_FAIL)
        return HS_RANGE_STATUS_SIGMA_FAIL;
    if (dev == DEV_SIGNAL_FAIL)
        return HS_RANGE_STATUS_SIGNAL_FAIL;
    return dev == DEV_PHASE_FAIL ? HS_RANGE_STATUS_OUT_OF_RANGE : HS_RANGE_STATUS_OTHER;
}

/* Start over from the boot check after `why`, said to the host (a sensor never
 * seen only every RANGEFINDER_ABSENT_REPORT_MS, so an unfitted bridge stays quiet). */
static void restart(hs_bridge_t *b, uint8_t why)
{
    if (seen || absent_ms >= RANGEFINDER_ABSENT_REPORT_MS) {
        report(b, why, 0, 0);
        absent_ms = 0;
    }
    state = S_WAIT_BOOT;
    wait_ms = RANGEFINDER_PERIOD_MS;
}

/* Issue the transaction of the current state (if-chains, not a switch: a jump
 * table is an indirect call the stack bound of `make size` cannot follow). */
static void issue(void)
{
    static const uint8_t start_ranging = 0x40;
    uint8_t st = state;
    if (st == S_BOOT) {
        reg(REG_SYSTEM_STATUS, 0, 0, 1);
    } else if (st == S_ID) {
        reg(REG_MODEL_ID, 0, 0, 2);
    } else if (st == S_CONFIG) {
        uint8_t chunk[CONFIG_CHUNK];
        uint8_t left = (uint8_t)(CONFIG_LEN - config_at);
        uint8_t n = left < CONFIG_CHUNK ? left : (uint8_t)CONFIG_CHUNK;
        for (uint8_t i = 0; i < n; i++)
            chunk[i] = pgm_read_byte(&default_config[config_at + i]);
        reg((uint16_t)(REG_CONFIG_FIRST + config_at), chunk, n, 0);
        if (in_flight)
            config_at = (uint8_t)(config_at + n);
    } else if (st == S_CAL_START || st == S_START) {
        reg(REG_MODE_START, &start_ranging, 1, 0);
    } else if (st == S_CAL_READY || st == S_READY) {
        reg(REG_TIO_HV_STATUS, 0, 0, 1);
    } else if (st == S_CAL_CLEAR || st == S_CLEAR) {
        write8(REG_INTERRUPT_CLEAR, 0x01);
    } else if (st == S_CAL_STOP) {
        write8(REG_MODE_START, 0x00);
    } else if (st == S_VHV_BOUND) {
        write8(REG_VHV_LOOP_BOUND, 0x09);
    } else if (st == S_VHV_INIT) {
        write8(REG_VHV_INIT, 0x00);
    } else if (st == S_BUDGET_A) {
        write16(REG_RANGE_A, BUDGET_50MS_A);
    } else if (st == S_BUDGET_B) {
        write16(REG_RANGE_B, BUDGET_50MS_B);
    } else if (st == S_OSC) {
        reg(REG_OSC_CALIBRATE, 0, 0, 2);
    } else if (st == S_PERIOD) {
        /* ST: the oscillator's calibration (10 bits) x period in ms x 1.075 */
        uint32_t clock = ((uint16_t)rx[0] << 8 | rx[1]) & 0x3FFu;
        uint32_t v = clock * RANGEFINDER_PERIOD_MS * 1075u / 1000u;
        uint8_t d[4] = {(uint8_t)(v >> 24), (uint8_t)(v >> 16), (uint8_t)(v >> 8), (uint8_t)v};
        reg(REG_INTERMEASUREMENT, d, 4, 0);
    } else if (st == S_STATUS) {
        reg(REG_RANGE_STATUS, 0, 0, 1);
    } else if (st == S_RANGE) {
        reg(REG_RANGE_MM, 0, 0, 2);
    }
}

/* The transaction of the current state succeeded: the next state. */
static void advance(hs_bridge_t *b)
{
    uint8_t st = state;
    if (st == S_BOOT) {
        if (rx[0] & 1u)
            state = S_ID;
        else if (++tries >= BOOT_TRIES)
            restart(b, HS_RANGE_STATUS_BAD_ID); /* answers, never boots */
        else
            wait_ms = READY_POLL_MS;
    } else if (st == S_ID) {
        if (rx[0] != 0xEAu || rx[1] != 0xCCu) {
            restart(b, HS_RANGE_STATUS_BAD_ID);
            return;
        }
        seen = true;
        config_at = 0;
        state = S_CONFIG;
    } else if (st == S_CONFIG) {
        if (config_at >= CONFIG_LEN)
            state = S_CAL_START;
    } else if (st == S_CAL_READY || st == S_READY) {
        if (rx[0] & 1u) {
            state = st == S_READY ? S_STATUS : S_CAL_CLEAR;
            since_ms = 0; /* the result came now: the next one is due a period from here */
        }
        else if (since_ms > READY_TIMEOUT_MS)
            restart(b, HS_RANGE_STATUS_OTHER); /* it stopped ranging */
        else
            wait_ms = READY_POLL_MS;
    } else if (st == S_STATUS) {
        device_status = rx[0] & 0x1Fu;
        state = S_RANGE;
    } else if (st == S_RANGE) {
        uint8_t rs = range_status(device_status);
        report(b, rs, device_status, rs == HS_RANGE_STATUS_OK ? (uint16_t)((uint16_t)rx[0] << 8 | rx[1]) : 0u);
        state = S_CLEAR;
    } else if (st == S_CLEAR) {
        /* the next result is due a period after this one was seen: look a little before */
        wait_ms = since_ms + READY_EARLY_MS < RANGEFINDER_PERIOD_MS
                      ? (uint8_t)(RANGEFINDER_PERIOD_MS - READY_EARLY_MS - since_ms) : 0u;
        state = S_WAIT;
    } else if (st == S_START) {
        wait_ms = RANGEFINDER_PERIOD_MS;
        since_ms = 0;
        state = S_WAIT;
    } else {
        state = (uint8_t)(st + 1u); /* the bring-up's straight line: S_CAL_START .. S_PERIOD */
        if (state == S_CAL_READY)
            since_ms = 0;
    }
}

void rangefinder_poll(hs_bridge_t *b, uint8_t elapsed_ms)
{
    /* the commonest pass, no tick and a wait running: what follows would
     * change nothing (called on every pass of the main loop) */
    if (!elapsed_ms && !in_flight && wait_ms)
        return;
    since_ms = (uint16_t)(since_ms + elapsed_ms);
    if (absent_ms < RANGEFINDER_ABSENT_REPORT_MS)
        absent_ms = (uint16_t)(absent_ms + elapsed_ms);
    if (in_flight) {
        twi_result_t r = twi_poll(elapsed_ms);
        if (r == TWI_BUSY)
            return;
        in_flight = false;
        if (r != TWI_DONE) {
            restart(b, HS_RANGE_STATUS_NO_ANSWER);
            if (r == TWI_NACK)
                seen = false; /* gone: said once now, then as for a sensor never seen */
            return;
        }
        advance(b);
        return;
    }
    if (wait_ms > elapsed_ms) {
        wait_ms = (uint8_t)(wait_ms - elapsed_ms);
        return;
    }
    wait_ms = 0;
    if (state == S_WAIT_BOOT) {
        tries = 0;
        state = S_BOOT;
    } else if (state == S_WAIT) {
        state = S_READY;
    }
    issue();
}
