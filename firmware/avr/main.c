/* The bridge's main loop: moves bytes between the interrupt-fed rings and the
 * portable core (firmware/core/bridge.h), runs one bus transaction at a time,
 * and sleeps when a whole pass found nothing to do. Nothing reaches the bus
 * until the core has something to send, i.e. until the host commands it. */
#include <avr/interrupt.h>
#include <avr/wdt.h>

#include "bootloader.h"
#include "bridge.h"
#include "bus_timer.h"
#include "config.h"
#include "eeprom_config.h"
#include "hw_watchdog.h"
#include "idle.h"
#include "pins.h"
#include "rangefinder.h"
#include "tick.h"
#include "uart_bus.h"
#include "uart_host.h"

/* BUS_GUARD: the line must stay idle a little longer before the driver may
 * rise (a reply just ended, a timeout passed, or a stray byte came). */
enum { BUS_IDLE, BUS_SENDING, BUS_AWAITING_REPLY, BUS_GUARD };

/* In .noinit: hs_bridge_init() clears it, but only after main() has taken the
 * wheel record (bridge.driven) the previous run left, which a watchdog,
 * reset-pin or brown-out reset keeps in SRAM (a power-on does not). */
static hs_bridge_t bridge __attribute__((section(".noinit")));
static uint8_t bus_state; /* a byte, not the enum's int: tested on every pass and on the latency path */
static uint16_t bus_ms;          /* ms the transaction in flight has taken */
static uint16_t bus_deadline_ms; /* ... and when it is abandoned */
static uint8_t bus_reply_len;    /* bytes of the reply awaited */

/* Feeds the received host bytes in place (both parts when the ring wraps),
 * and stops after a delimiter, which may have completed a frame, so that
 * frame reaches the bus before more input is read. It also stops when another
 * source wants the loop (idle_event): a host line about as fast as the
 * decoder would otherwise keep it here, the bus idle (gaps of a whole frame)
 * and the hardware watchdog unfed. True when it stopped with work left (a
 * delimiter, or bytes still waiting, which no new interrupt may announce). */
static __attribute__((noinline)) bool pump_host_rx(void)
{
    for (bool first = true;; first = false) {
        const uint8_t *bytes;
        uint8_t n = uart_host_rx_peek(&bytes);
        if (!n) {
            /* the receiver's overrun count, off the motion latency path */
            uint8_t overruns = uart_host_take_overruns();
            if (overruns)
                hs_bridge_note_overruns(&bridge, overruns);
            return false;
        }
        /* one run at least per pass: with the bus busy an event is nearly
         * always pending, and host bytes must not wait behind it for ever */
        if (idle_event && !first)
            return true; /* bytes left: the loop must come round without sleeping */
        uart_host_rx_wake_head = (uint8_t)(uart_host_rx_tail + n + HS_HOST_RX_WAKE_BYTES);
        /* all that waits, or its first part when the ring wraps (read after
         * the store: a byte come before it is counted here, one after it
         * meets the new wake_head) */
        bool all = n == (uint8_t)(uart_host_rx_head - uart_host_rx_tail);
        uint8_t k = hs_bridge_host_rx_buf(&bridge, bytes, n);
        bool delimiter = bytes[k - 1u] == HS_FRAME_DELIMITER;
        uart_host_rx_consume(k);
        if (delimiter)
            return true;
        /* Fewer than a wake's worth came meanwhile: sleep until the receiver
         * wakes the loop for them (at wake_head, set above, or for a
         * delimiter among them), rather than chase the line a byte or two a
         * call (an UPDATE at 1 Mbit/s took 14 calls for its 60 bytes, each
         * paying the decoder's entry; firmware/sim/profile.py). Not when the
         * ring had wrapped: the bytes past its end came before wake_head was
         * set, and the wake of a delimiter among them is spent. */
        if (all && (uint8_t)(uart_host_rx_head - uart_host_rx_tail) < HS_HOST_RX_WAKE_BYTES)
            return false;
    }
}

/* One character of idle (HS_BUS_IDLE_BEFORE_DE_BITS) from now, at the
 * current bus baud: a bit lasts (UBRR + 1) / 2 us. The counts are kept for
 * the baud they were worked out for (a 32-bit division otherwise). */
static uint16_t guard_counts(void)
{
    static uint16_t for_baud = 0xFFFFu; /* none yet */
    static uint16_t counts;
    uint8_t ubrr = uart_bus_baud();
    if (ubrr != for_baud) {
        uint32_t us = ((uint32_t)(ubrr + 1u) * HS_BUS_IDLE_BEFORE_DE_BITS + 1u) / 2u;
        counts = (uint16_t)bus_timer_counts(us);
        for_baud = ubrr;
    }
    return counts;
}

static void begin_guard(void)
{
    bus_timer_start(guard_counts());
    bus_state = BUS_GUARD;
}

/* A guard this short (a few bit times at 1 Mbps: tens of us) is waited out
 * in place after a reply, so the next request starts at once instead of a
 * main-loop pass later; the frames for the host are encoded after it, while
 * it is on the wire. The wait polls an SRAM flag, never a UART register. */
#define GUARD_SPIN_MAX_UBRR 3u /* 500 kbit/s: 11 bit times = 22 us */
static void wait_short_guard(void)
{
    if (bus_state != BUS_GUARD || uart_bus_baud() > GUARD_SPIN_MAX_UBRR)
        return;
    while (!bus_timer_expired)
        ;
}

/* Deadline of a transaction, whole ms: its bytes at 11 bit times plus the
 * reply timeout, in us, divided by 512 (about twice the expected duration,
 * without a 32-bit division on the latency path), plus the slack. */
static uint16_t deadline_ms(const hs_bus_xfer_t *x)
{
    uint32_t us = (uint32_t)x->len * 11u * (x->baud + 1u) / 2u + x->reply_timeout_us;
    return (uint16_t)((us >> HS_BUS_DEADLINE_SHIFT) + 1u + HS_BUS_DEADLINE_SLACK_MS);
}

static bool pump_host_tx(void);

/* deadline_ms() of the sweep's READ, which is the same one after another:
 * kept for the last one asked (its 32-bit products cost a hundred cycles) */
static uint16_t read_deadline_ms(const hs_bus_xfer_t *x)
{
    static uint32_t for_timeout = 0xFFFFFFFFul;
    static uint8_t for_baud, for_len;
    static uint16_t ms;
    if (x->reply_timeout_us != for_timeout || x->baud != for_baud || x->len != for_len) {
        ms = deadline_ms(x);
        for_timeout = x->reply_timeout_us;
        for_baud = x->baud;
        for_len = x->len;
    }
    return ms;
}

static inline __attribute__((always_inline)) void start(const hs_bus_xfer_t *x, uint8_t ready)
{
    if (x->baud != uart_bus_baud())
        uart_bus_set_baud(x->baud);
    bus_state = x->expect_reply ? BUS_AWAITING_REPLY : BUS_SENDING;
    bus_reply_len = x->reply_len;
    bus_ms = 0;
    uart_bus_send(x->bytes, x->len, ready, x->expect_reply ? x->reply_len : 0u, x->reply_timeout_us);
}

/* The sweep's turnaround: with a READ's whole reply in, the next READ (built
 * while this one was on the wire) goes out first, as soon as the line has been
 * idle for the guard, and the reply is taken after (hs_bridge_bus_ahead: the
 * core is sure to start that READ next). This keeps the reply's checks and its
 * TELEMETRY off the path between one reply and the next request, which sets
 * the sweep's pace. Only at the bauds whose guard is waited out in place. True
 * when it turned the bus round. */
static __attribute__((noinline)) bool turn_ahead(const uint8_t *bytes, uint8_t n)
{
    uint8_t ubrr = uart_bus_baud();
    if (ubrr > GUARD_SPIN_MAX_UBRR)
        return false;
    const hs_bus_xfer_t *ahead = hs_bridge_bus_ahead(&bridge, bytes, n);
    if (!ahead || ahead->baud != ubrr)
        return false;
    /* Timer1 runs on as the reply timer until it expires (it then stops, and
     * the line's idle time is no longer told): timed by it, no UART polled */
    uint8_t guard = (uint8_t)guard_counts();
    while (uart_bus_idle_counts() <= guard)
        if (bus_timer_expired)
            return false;
    /* The reply's slots are handed back first, so the ring is empty when the
     * next READ starts and its reply lies in one run again (uart_bus_send
     * restarts it at 0). The reply is read in place after the start, not
     * copied out: from uart_bus_send() on, DE is on and the receive interrupt
     * stores nothing (uart_bus.c), and it stays on for the whole 8-byte
     * request (80 us at 1 Mbit/s), long after the take below. */
    uart_bus_rx_consume(bus_reply_len); /* the READ's, whole in bytes[] (hs_bridge_bus_ahead) */
    bus_timer_stop();
    start(ahead, ahead->len);
    hs_bridge_bus_take_ahead(&bridge, bytes);
    uint8_t ready;
    const hs_bus_xfer_t *x = hs_bridge_bus_begin(&bridge, &ready);
    if (x != &bridge.xfer || x->bytes != ahead->bytes) { /* not what the core promised: never seen */
        uart_bus_abort();
        if (x)
            hs_bridge_bus_abort(&bridge);
        begin_guard();
        return true;
    }
    bus_deadline_ms = read_deadline_ms(x);
    hs_bridge_bus_prepare(&bridge);
    pump_host_tx(); /* the TELEMETRY just deferred, while the READ is on the wire */
    return true;
}

/* The bus receiver's error counts, to the core: off the motion latency path. */
static void take_bus_errors(void)
{
    uint8_t framing, overruns;
    uart_bus_take_errors(&framing, &overruns);
    if (framing | overruns)
        hs_bridge_note_bus_errors(&bridge, framing, overruns);
}

static void pump_bus(uint8_t ms)
{
    if (bus_state == BUS_SENDING && uart_bus_take_sent()) {
        hs_bridge_bus_sent(&bridge);
        bus_state = BUS_IDLE;
    }
    const uint8_t *bytes;
    uint8_t n;
    /* A reply still arriving waits in the ring (the loop is woken when its
     * last byte comes, uart_bus.c), so it reaches the core in one run, which
     * is checked at once; at the timeout the core takes whatever came. */
    while ((n = uart_bus_rx_peek(&bytes)) != 0) {
        if (bus_state == BUS_AWAITING_REPLY && uart_bus_rx_count() < bus_reply_len && !bus_timer_expired)
            break; /* partial */
        if (bus_state == BUS_AWAITING_REPLY && turn_ahead(bytes, n))
            return;
        /* Every byte goes to the core, which also drains strays; a whole
         * reply in one run is checked at once. */
        bool done;
        uart_bus_rx_consume(hs_bridge_bus_rx_buf(&bridge, bytes, n, &done));
        if (bus_state == BUS_AWAITING_REPLY ? done : bus_state != BUS_SENDING) {
            /* the reply's last byte came long enough ago (its handling took
             * longer than the guard at fast bauds): the line is ours */
            bool idle = bus_state == BUS_AWAITING_REPLY && uart_bus_idle_counts() > guard_counts();
            bus_timer_stop();
            if (idle)
                bus_state = BUS_IDLE;
            else
                begin_guard(); /* from the reply's (or a stray byte's) RXC */
        }
    }
    if (bus_state == BUS_AWAITING_REPLY && bus_timer_take_expired()) {
        hs_bridge_bus_timeout(&bridge);
        begin_guard(); /* a late reply may be on its way */
    }
    wait_short_guard();
    if (bus_state == BUS_GUARD && bus_timer_take_expired())
        bus_state = BUS_IDLE;
    if (bus_state == BUS_SENDING || bus_state == BUS_AWAITING_REPLY) {
        bus_ms = (uint16_t)(bus_ms + ms);
        if (bus_ms > bus_deadline_ms) { /* a TXC or timer interrupt that never came */
            uart_bus_abort();
            hs_bridge_bus_abort(&bridge);
            begin_guard();
        }
    }
    if (bus_state != BUS_IDLE) {
        take_bus_errors();
        return;
    }
    uint8_t ready;
    const hs_bus_xfer_t *x = hs_bridge_bus_begin(&bridge, &ready);
    if (!x) {
        take_bus_errors();
        return;
    }
    if (x->len == 0) { /* nothing to put on the wire: finish without touching the bus */
        if (x->expect_reply)
            hs_bridge_bus_timeout(&bridge);
        else
            hs_bridge_bus_sent(&bridge);
        return;
    }
    /* The header leaves while the rest is built: at 1 Mbps a byte lasts 160
     * cycles and a servo slice takes a few tens to build, so the line never waits. */
    start(x, ready);
    while (ready < x->len) {
        ready = hs_bridge_bus_fill(&bridge);
        uart_bus_extend(ready);
    }
    bus_deadline_ms = deadline_ms(x); /* needed from the next pass on: off the latency path */
    hs_bridge_bus_prepare(&bridge);    /* the next READ, built while this one is on the wire */
    take_bus_errors();
}

/* A reply whose last byte has come while the pass was elsewhere: the next
 * request waits on it, so the pass turns the bus round at once (between its
 * stages) rather than at its next start, which was 60 us later on average in
 * a telemetry sweep (firmware/sim/profile.py, the trace). */
static inline void turn_round(void)
{
    /* not ahead of host bytes come meanwhile: a motion frame among them goes
     * first, after the pass's next decoding */
    if (bus_state == BUS_AWAITING_REPLY && uart_bus_rx_count() >= bus_reply_len &&
        uart_host_rx_head == uart_host_rx_tail)
        pump_bus(0);
}

/* True when it moved bytes: room for another reply in the core's buffer. */
static bool pump_host_tx(void)
{
    uint8_t *space;
    uint8_t room = uart_host_tx_space(&space);
    if (!room)
        return false;
    uint8_t n = hs_bridge_host_tx(&bridge, space, room);
    uart_host_tx_commit(n);
    return n != 0;
}

static void pump_config(void)
{
    hs_config_t cfg;
    if (hs_bridge_take_config_write(&bridge, &cfg))
        eeprom_config_store(&cfg);
    if (eeprom_config_poll())
        hs_bridge_config_saved(&bridge);
}

int main(void)
{
    uint8_t cause = hw_watchdog_reset_cause();
    hw_watchdog_start();
    pins_init();

    hs_config_t cfg;
    bool stored = eeprom_config_load(&cfg);
    hs_wheel_record_t driven = bridge.driven; /* checked by its CRC in the core */
    hs_bridge_init(&bridge, &cfg, cause, !stored);
    hs_bridge_boot(&bridge, HS_HOST_BAUD);
    if (!(cause & (1u << PORF)))
        hs_bridge_boot_driven(&bridge, &driven);

    uart_host_init();
    uart_bus_init();
    bus_timer_init();
    tick_init();
    rangefinder_init();
    idle_init();
    sei();

    /* A wake for host bytes alone only feeds the decoder; a delimiter or any
     * other interrupt (bus, timers, host TX) earns the full pass. The
     * hardware watchdog is fed only by a full pass that saw the 1 kHz tick
     * advance: a loop stuck anywhere, or spinning without the tick that
     * drives the bus deadline and the link failsafe, gets the chip reset. */
    for (;;) {
        idle_begin_pass();
        bool more = pump_host_rx();
        if (more || idle_event) {
            idle_event = 0; /* before polling: a later event comes round again */
            uint8_t ms = tick_take_ms();
            pump_bus(ms);
            rangefinder_poll(&bridge, ms);
            turn_round();
            if (ms) {
                wdt_reset();
                hs_bridge_tick_ms(&bridge, ms);
                turn_round();
            }
            /* A read waits for room for its reply in the core's buffer, so
             * once bytes have moved on, the bus gets a second look (motion
             * keeps its place first in the pass for latency). */
            if (pump_host_tx() && bus_state == BUS_IDLE)
                pump_bus(0);
            turn_round();
            pump_config();
            if (bus_state == BUS_IDLE)
                bootloader_poll();
        }
        if (!more)
            idle_sleep();
    }
}
