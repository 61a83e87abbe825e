/* Build settings of the bridge: the one place for rates, buffer sizes,
 * watchdog and bus margins, for the portable core and the AVR HAL alike
 * (plain numbers, no AVR headers). Override on the command line, e.g.
 * `make firmware HOST_BAUD=250000`. */
#ifndef HS_CONFIG_H
#define HS_CONFIG_H

/* ------------------------------------------------------------ host link */

/* Host line rate, bit/s. 250000 is exact at 16 MHz (U2X = 0, 16x sampling)
 * and within the rating of a MAX3232E (250 kbit/s) and of every TTL
 * USB-serial adapter; a classic MAX232 (120 kbit/s) needs 76800 (+0.16 %) or
 * 57600 (-0.8 %), see firmware/HARDWARE.md. The HAL refuses a rate whose
 * error exceeds the datasheet's recommended receiver error (uart_host.c)
 * unless HS_HOST_BAUD_INEXACT_OK is defined. */
#ifndef HS_HOST_BAUD
#define HS_HOST_BAUD 250000UL
#endif

/* The fastest host rate the firmware sustains, refused above at build time
 * (uart_host.c). At 1 Mbit/s a byte arrives every 160 cycles and its receive
 * interrupt plus the frame decoder take about 100 of them; at 2 Mbit/s (80
 * cycles a byte, U2X) the bus interrupts come on top and the receive ring
 * overflows: 922 of 2000 bytes were lost under simavr. */
#define HS_HOST_BAUD_MAX 1000000UL

/* UART0 rings in the HAL (powers of two, at most 128: 8-bit indices). */
#define HS_HOST_RX_RING 128u
#define HS_HOST_TX_RING 128u
/* Host bytes the receive interrupt lets gather before it wakes the main
 * loop, a frame delimiter aside (which always wakes it: a frame is complete).
 * Above 115200 bit/s the decoder then takes runs of bytes instead of one a
 * wake, whose pass and call cost several times the byte (a 60-byte UPDATE
 * frame at 1 Mbit/s: firmware/sim/profile.py); the frame's last bytes are
 * decoded after its delimiter, at most HS_HOST_RX_WAKE_BYTES - 1 of them
 * (about 2 us each), which SPEC.md's latency ranges count: 16 at 1 Mbit/s (a
 * 60-byte UPDATE in 5 runs rather than 14: a full UPDATE 23,900 -> 18,000
 * cycles with the other issue 21 work; the loop sleeps between runs,
 * main.c pump_host_rx), 4 at 250k-500k. At 115200 and
 * below every byte wakes it: the motion latency bound (100 us) is there. The
 * 1 kHz tick wakes the loop too, so bytes never wait longer than 1 ms. */
#if HS_HOST_BAUD >= 1000000UL
#define HS_HOST_RX_WAKE_BYTES 16u
#elif HS_HOST_BAUD > 115200UL
#define HS_HOST_RX_WAKE_BYTES 4u
#else
#define HS_HOST_RX_WAKE_BYTES 1u
#endif

/* The core's buffer of encoded frames for the host: one largest frame
 * (HS_MAX_WIRE, 88 B) plus room for the ACK and TELEMETRY around it. */
#define HS_HOST_TX_SIZE 160u

/* ------------------------------------------------------------- the bus */

/* UART1 receive ring (power of two, at most 128). */
#define HS_BUS_RX_RING 128u

/* Turnaround, in bit times of the bus baud. Before the driver rises: this
 * much idle after the last received byte's RXC or a reply timeout (one
 * character of 10 bits, plus the half stop bit still on the line at RXC,
 * rounded up), so a late reply is never driven over. After it rises: this
 * much mark before the first start bit, so every receiver sees idle line. */
#define HS_BUS_IDLE_BEFORE_DE_BITS 11u
#define HS_BUS_MARK_AFTER_DE_BITS 1u

/* Reply timeout = return delay + reply bytes x 11 bit times x 1.25 + this. */
#define HS_REPLY_TIMEOUT_MARGIN_US 100u

/* A transaction that has not ended (TXC, reply or reply timeout) after its
 * expected duration in us >> SHIFT ms (9: about twice the duration) + SLACK
 * ms is abandoned: driver off, UART1 reset, STATUS.bus_aborts counted. SLACK
 * covers the 1 ms tick granularity. */
#define HS_BUS_DEADLINE_SHIFT 9u
#define HS_BUS_DEADLINE_SLACK_MS 2u

/* ---------------------------------------------------------- watchdog */

/* Hardware watchdog period (15, 30, 60, 120, 250, 500, 1000 or 2000 ms),
 * fed only on main-loop passes that saw the 1 kHz tick advance. */
#define HS_HW_WATCHDOG_MS 120u

#endif
