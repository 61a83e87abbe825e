/* UART0: the host link (RS-232 via MAX232), 8N1 at HS_HOST_BAUD (build-time,
 * default 115200, up to 1 Mbps). Interrupt-driven RX and TX rings; the main
 * loop only moves bytes between the rings and the bridge core. */
#ifndef HS_UART_HOST_H
#define HS_UART_HOST_H

#include <stdbool.h>
#include <stdint.h>

#include "config.h"
#include "uart_ring.h"

void uart_host_init(void);
/* The receive ring (uart_ring.h), written by the RX interrupt. */
extern uint8_t uart_host_rx_buf[HS_HOST_RX_RING];
extern volatile uint8_t uart_host_rx_head, uart_host_rx_tail;
/* The receiver wakes the main loop for a delimiter, or when rx_head reaches
 * this (or passes it, within 127): the loop sets it HS_HOST_RX_WAKE_BYTES
 * (config.h) beyond the bytes it takes, so bytes that come while it decodes
 * do not wake it again before a run's worth waits. One byte: its store is
 * atomic. */
extern volatile uint8_t uart_host_rx_wake_head;
/* Received bytes in place: *bytes points at the oldest; returns how many
 * follow it contiguously (the ring may hold more past its end). */
static inline uint8_t uart_host_rx_peek(const uint8_t **bytes)
{
    return uart_ring_peek(uart_host_rx_buf, HS_HOST_RX_RING, &uart_host_rx_head, &uart_host_rx_tail, bytes);
}
/* Frees the n oldest received bytes (after uart_host_rx_peek). */
static inline void uart_host_rx_consume(uint8_t n) { uart_ring_consume(&uart_host_rx_tail, n); }
/* Receive overruns (ring full or hardware DOR) since the previous call. */
uint8_t uart_host_take_overruns(void);
/* Contiguous free space in the TX ring: *out points at it; returns its size. */
uint8_t uart_host_tx_space(uint8_t **out);
/* Hands n bytes written into the space to the transmitter. */
void uart_host_tx_commit(uint8_t n);

#endif
