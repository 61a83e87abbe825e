/* Bridge logic: host frames in, Dynamixel transactions out, replies back.
 *
 * Portable C99, no AVR headers, no clock: time enters only through
 * hs_bridge_tick_ms(). The caller owns the storage (static on the AVR, a
 * cffi-allocated struct in tests) and drives it from a main loop:
 *
 *   host UART RX byte   -> hs_bridge_host_rx(b, byte)
 *                          (or bytes in bulk: hs_bridge_host_rx_buf, cheaper per byte)
 *   1 ms timer          -> hs_bridge_tick_ms(b, 1)
 *   host UART TX room   <- hs_bridge_host_tx(b, buf, room)
 *   bus idle            -> x = hs_bridge_bus_next(b); send x->bytes at x->baud
 *   bus RX byte         -> if (hs_bridge_bus_rx(b, byte)) transaction done
 *   reply timer expired -> hs_bridge_bus_timeout(b)
 *   sent, no reply due  -> hs_bridge_bus_sent(b)
 *
 * Streamed variant of "bus idle" for a HAL whose transmitter can start on a
 * partly built packet (lower latency: a SYNC_WRITE's header goes out while
 * its servo slices are appended):
 *   x = hs_bridge_bus_begin(b, &ready); start sending x->bytes[0..ready)
 *   while (ready < x->len) { ready = hs_bridge_bus_fill(b); let the line have bytes up to ready }
 * bytes[0..ready) never change once reported. Fill to completion before any
 * other hs_bridge_* call, so the packet is one snapshot of the commands.
 *
 * bus_rx must see only bytes from the servos, not the bridge's own echo
 * (keep the RS-485 receiver off or RXEN clear while transmitting).
 *
 * Exactly one bus transaction is in flight at a time; the HAL must finish it
 * (reply complete, timeout, or sent-without-reply) before asking for the next.
 * Motion packets go before telemetry reads, so telemetry never stalls motion.
 */
#ifndef HS_BRIDGE_H
#define HS_BRIDGE_H

#include <stdbool.h>
#include <stdint.h>

#include "bridge_state.h" /* hs_bridge_t, hs_config_t, hs_bus_xfer_t: full types so callers can allocate them */

/* Defaults from protocol/spec.toml limits. */
void hs_config_defaults(hs_config_t *cfg);
/* EEPROM image with CRC: encode into buf (returns length), decode returns false on bad CRC/range. */
#define HS_CONFIG_IMAGE_LEN(n_servos) (18u + (n_servos))
#define HS_CONFIG_IMAGE_MAX HS_CONFIG_IMAGE_LEN(HS_MAX_SERVOS)
uint8_t hs_config_serialize(const hs_config_t *cfg, uint8_t *buf, uint8_t max);
bool hs_config_deserialize(hs_config_t *cfg, const uint8_t *buf, uint8_t len);

/* reset_cause is reported in IDENTIFY (the AVR passes MCUCSR). config_defaulted sets STATUS flag CONFIG_DEFAULTED. */
void hs_bridge_init(hs_bridge_t *b, const hs_config_t *cfg, uint8_t reset_cause, bool config_defaulted);
/* After a hardware reset (not in tests that only want a fresh core): notes
 * the host line rate for IDENTIFY (bit/s as configured, not as achieved), queues
 * the unsolicited STATUS that tells the host about the reset, and, when the
 * config came from storage and names wheels, arms the boot stop: one Moving
 * Speed 0 SYNC_WRITE to every wheel HS_BOOT_STOP_MS later, unless a session
 * opens first. A reset mid-climb thus never leaves the wheels running. */
void hs_bridge_boot(hs_bridge_t *b, uint32_t host_baud);
/* True when r holds a wheel table a previous run wrote (range and CRC). */
bool hs_wheel_record_valid(const hs_wheel_record_t *r);
/* After hs_bridge_boot, on a reset that kept SRAM (MCUCSR without PORF): the
 * record the previous run left in b->driven, copied out before
 * hs_bridge_init cleared it. When valid, the boot stop goes to its wheels at
 * its baud instead of the config's (wheels driven by the default table or by
 * an unsaved CONFIG are stopped too), and it stays in b->driven for the next
 * reset until a wheel packet goes out under the active table. */
void hs_bridge_boot_driven(hs_bridge_t *b, const hs_wheel_record_t *driven);

void hs_bridge_host_rx(hs_bridge_t *b, uint8_t byte);
/* Takes up to n host bytes and stops after one that completed a good frame,
 * so the HAL can start the bus before it feeds more. Returns the count taken. */
uint8_t hs_bridge_host_rx_buf(hs_bridge_t *b, const uint8_t *bytes, uint8_t n);
/* Copies up to max pending encoded host bytes into out; returns the count. */
uint8_t hs_bridge_host_tx(hs_bridge_t *b, uint8_t *out, uint8_t max);
/* A host-RX overrun seen by the HAL (ring full, DOR): counted in STATUS.overruns. */
void hs_bridge_note_overrun(hs_bridge_t *b);
/* n of them at once (a HAL under a flood of input sees many per pass). */
void hs_bridge_note_overruns(hs_bridge_t *b, uint8_t n);
/* Bus receive errors seen by the HAL: bytes dropped for a framing error, bytes
 * lost to a data overrun or a full ring (STATUS.bus_framing_errors, bus_overruns). */
void hs_bridge_note_bus_errors(hs_bridge_t *b, uint8_t framing, uint8_t overruns);

void hs_bridge_tick_ms(hs_bridge_t *b, uint16_t elapsed_ms);

const hs_bus_xfer_t *hs_bridge_bus_next(hs_bridge_t *b); /* NULL when nothing to do; the packet is complete */
/* As bus_next, but only x->bytes[0..*ready) are built yet (ready >= 1; x->len is final). */
const hs_bus_xfer_t *hs_bridge_bus_begin(hs_bridge_t *b, uint8_t *ready);
/* Builds more of the packet begun; returns how many bytes are ready (x->len when complete). */
uint8_t hs_bridge_bus_fill(hs_bridge_t *b);
/* Optional, while a transaction is on the wire: builds the next READ due
 * (a request's or the sweep's) so that it starts at once when the bus is
 * free; its turn is taken now. hs_bridge_bus_begin() starts it after any
 * motion or PASSTHROUGH that comes first. */
void hs_bridge_bus_prepare(hs_bridge_t *b);
/* Optional, the turnaround of a telemetry sweep: with the awaited reply in
 * bytes[0..n) (not yet given to hs_bridge_bus_rx_buf), the READ that
 * hs_bridge_bus_rx_buf() and then hs_bridge_bus_begin() are certain to start
 * (complete: ready = len), or NULL when that is not certain. Changes nothing:
 * the HAL may put it on the wire first, then hand the reply over
 * (hs_bridge_bus_take_ahead) and call hs_bridge_bus_begin(), which returns
 * it (the same bytes). */
const hs_bus_xfer_t *hs_bridge_bus_ahead(hs_bridge_t *b, const uint8_t *bytes, uint8_t n);
/* The reply hs_bridge_bus_ahead() was given (the same bytes, or a copy), taken
 * as hs_bridge_bus_rx_buf() would (it ends the transaction). hs_bridge_bus_ahead()
 * checks its header only (the next READ follows a bad checksum too); its
 * checksum is checked here, off the turnaround. */
void hs_bridge_bus_take_ahead(hs_bridge_t *b, const uint8_t *reply);
bool hs_bridge_bus_rx(hs_bridge_t *b, uint8_t byte);      /* true when the awaited status packet is complete */
/* Bytes in bulk: takes up to n and stops after the one that completed the
 * awaited packet (*done set); returns the count taken. A READ's whole reply
 * in one run is checked at once, much cheaper than byte by byte. */
uint8_t hs_bridge_bus_rx_buf(hs_bridge_t *b, const uint8_t *bytes, uint8_t n, bool *done);
void hs_bridge_bus_timeout(hs_bridge_t *b);
void hs_bridge_bus_sent(hs_bridge_t *b);
/* The HAL gave up on the transaction in flight at its deadline (a TXC or
 * reply timer that never came) and reset the bus UART: it ends like a
 * timeout towards the host and counts in STATUS.bus_aborts. */
void hs_bridge_bus_abort(hs_bridge_t *b);

/* True once after a SAVE_CONFIG found the active config unsaved; copies it
 * for the HAL to store in EEPROM. */
bool hs_bridge_take_config_write(hs_bridge_t *b, hs_config_t *out);
/* The HAL has finished writing the config it took: STATUS flag
 * CONFIG_UNSAVED clears, unless a CONFIG changed the active one meanwhile. */
void hs_bridge_config_saved(hs_bridge_t *b);

/* The height sensor's HAL driver made a measurement (or found the sensor
 * failing): queue a RANGE message for the host, in a session only. status is
 * a HS_RANGE_STATUS_*; range_mm means a distance only with status OK. */
void hs_bridge_report_range(hs_bridge_t *b, uint8_t count, uint8_t status, uint8_t device_status,
                            uint16_t range_mm);

/* HAL hook, called by the core (not by the HAL's main loop): an accepted
 * ENTER_BOOTLOADER, at a standstill. False when this build has no bootloader
 * (the request gets NACK NO_BOOTLOADER and nothing else happens); true when
 * the HAL will hand the chip to its bootloader once the ACK has left. */
bool hal_enter_bootloader(void);

#endif
