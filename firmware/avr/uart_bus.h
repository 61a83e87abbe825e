/* UART1: the half-duplex RS-485 Dynamixel bus, 8N1 with U2X, so UBRR1 equals
 * the Dynamixel baud value (bps = 2e6 / (v + 1) at 16 MHz; 1 = 1 Mbps,
 * 34 = the factory 57142 bps). The driver-enable pin rises one bit time
 * before the first byte and falls as the first instruction of the TXC
 * interrupt, after the last stop bit; that interrupt also starts the reply
 * timeout. Bytes heard while driving (an echo, when /RE is not tied to DE)
 * are discarded, bytes with a framing error dropped and counted. */
#ifndef HS_UART_BUS_H
#define HS_UART_BUS_H

#include <stdbool.h>
#include <stdint.h>

#include "config.h"
#include "uart_ring.h"

void uart_bus_init(void);
/* Only while no transmission is in progress. */
void uart_bus_set_baud(uint8_t dxl_baud);
extern uint8_t uart_bus_ubrr;
static inline uint8_t uart_bus_baud(void) { return uart_bus_ubrr; }
/* Sends len (>= 1) bytes from bytes, of which the first ready (>= 1) exist
 * yet; uart_bus_extend() says when more do. Sent bytes must stay untouched
 * until the transmission ends. If the line catches up with the builder it
 * pauses with the driver on (a gap within the packet, never a cut).
 * reply_len != 0: a reply of that many bytes is expected, and a reply
 * timeout of reply_timeout_us starts at TXC; otherwise uart_bus_take_sent()
 * reports the end. */
void uart_bus_send(const uint8_t *bytes, uint8_t len, uint8_t ready, uint8_t reply_len,
                   uint32_t reply_timeout_us);
/* bytes[0..ready) now exist (ready only grows, up to len). */
void uart_bus_extend(uint8_t ready);
/* True once after a no-reply transmission's last stop bit left. */
bool uart_bus_take_sent(void);
/* The receive ring (uart_ring.h), written by the RX interrupt. */
extern uint8_t uart_bus_rx_buf[HS_BUS_RX_RING];
extern volatile uint8_t uart_bus_rx_head, uart_bus_rx_tail, uart_bus_rx_n;
/* The received bytes that lie contiguous in the ring (both parts come in
 * turn when it wraps); the count, 0 when none. Hand them back with consume. */
static inline uint8_t uart_bus_rx_peek(const uint8_t **bytes)
{
    return uart_ring_peek(uart_bus_rx_buf, HS_BUS_RX_RING, &uart_bus_rx_head, &uart_bus_rx_tail, bytes);
}
/* Reply-timer counts (bus_timer.h) since the newest byte was received, while
 * the reply timer runs (up to 255; the true idle time is at least one count
 * less). */
uint8_t uart_bus_idle_counts(void);
/* Bytes received since the last uart_bus_send() (saturates at 255). */
static inline uint8_t uart_bus_rx_count(void) { return uart_bus_rx_n; }
static inline void uart_bus_rx_consume(uint8_t n) { uart_ring_consume(&uart_bus_rx_tail, n); }
/* Bytes dropped for a framing error, and bytes lost to an overrun (DOR1 or
 * a full ring), since the previous call. */
void uart_bus_take_errors(uint8_t *framing, uint8_t *overruns);
/* Abandons the transmission or reply in flight: driver off, timer stopped,
 * UART1 disabled and re-enabled (its buffers flushed), received bytes dropped. */
void uart_bus_abort(void);

#endif
