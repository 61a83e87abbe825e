#include "uart_bus.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "bus_timer.h"
#include "hs_proto.h"
#include "idle.h"
#include "pins.h"

#if F_CPU != 16000000UL
#error "UBRR1 = Dynamixel baud value holds only at 16 MHz with U2X"
#endif

#define UCSRB_IDLE ((1u << RXCIE1) | (1u << RXEN1) | (1u << TXEN1))
#define BARRIER() __asm__ __volatile__("" ::: "memory")

#define RX_SIZE 128u
static uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;

/* Transmission state. tx_bytes and tx_len are set by uart_bus_send() before
 * the interrupts that read them are enabled. The packet may still be being
 * built: the main loop publishes how many bytes exist in tx_ready (one byte,
 * so its stores and loads are atomic), after the bytes themselves (BARRIER).
 * The UDRE ISR alone advances tx_pos; it never passes tx_ready, and if it
 * catches up it parks (UDRIE off, DE still on) until uart_bus_extend(). */
static const uint8_t *tx_bytes;
static volatile uint8_t tx_pos, tx_len, tx_ready;
static volatile bool tx_expect_reply;
static volatile uint16_t tx_reply_timeout_us;
static volatile bool tx_sent;
static uint8_t baud;

/* The last byte: clear a stale TXC (the line may have idled within the
 * packet), write the byte, then wait for its TXC. Clearing after the write
 * would be as safe on the chip, where a byte lasts 10 bit times, but simavr
 * ends a byte written late at its next TX pump tick, possibly cycles later,
 * and that TXC would be cleared and lost (DE stuck on, the bus hung). */
static inline void send_last(uint8_t c)
{
    UCSR1A = (uint8_t)((1u << TXC1) | (1u << U2X1));
    UDR1 = c;
    UCSR1B = (uint8_t)(UCSRB_IDLE | (1u << TXCIE1));
}

ISR(USART1_RX_vect)
{
    IDLE_ISR_ENTER();
    uint8_t c = UDR1;
    uint8_t head = rx_head;
    if (hs_de_is_on() || (uint8_t)(head - rx_tail) == RX_SIZE)
        return; /* our own echo, or no room: the core sees a bad or short reply */
    rx_buf[head & (RX_SIZE - 1u)] = c;
    rx_head = (uint8_t)(head + 1u);
}

ISR(USART1_UDRE_vect)
{
    IDLE_ISR_BUSY(); /* feeding the line needs no pass (parked: the main loop is filling) */
    uint8_t i = tx_pos;
    if (i == tx_ready) { /* caught up with the builder: wait for uart_bus_extend() */
        UCSR1B = UCSRB_IDLE;
        return;
    }
    uint8_t c = tx_bytes[i++];
    tx_pos = i;
    if (i == tx_len)
        send_last(c);
    else
        UDR1 = c;
}

/* The last stop bit has left: release the driver, then time the reply or report. */
ISR(USART1_TX_vect)
{
    IDLE_ISR_ENTER();
    hs_de_off();
    UCSR1B = UCSRB_IDLE;
    if (tx_expect_reply)
        bus_timer_start(tx_reply_timeout_us);
    else
        tx_sent = true;
}

void uart_bus_init(void)
{
    UCSR1B = UCSRB_IDLE;
    uart_bus_set_baud(HS_BUS_BAUD_DEFAULT);
}

void uart_bus_set_baud(uint8_t dxl_baud)
{
    /* UBRRH, U2X and UCSRC before UBRRL: simavr derives its timing on the UBRRL write */
    UBRR1H = 0;
    UCSR1A = (uint8_t)(1u << U2X1);
    UCSR1C = (uint8_t)((1u << UCSZ11) | (1u << UCSZ10)); /* 8N1, asynchronous */
    UBRR1L = dxl_baud;
    baud = dxl_baud;
}

uint8_t uart_bus_baud(void)
{
    return baud;
}

void uart_bus_send(const uint8_t *bytes, uint8_t len, uint8_t ready, bool expect_reply,
                   uint16_t reply_timeout_us)
{
    tx_expect_reply = expect_reply;
    tx_reply_timeout_us = reply_timeout_us;
    tx_sent = false;
    hs_de_on();
    tx_bytes = bytes;
    tx_len = len;
    tx_ready = ready;
    tx_pos = 1;
    /* first byte without waiting for an interrupt: lowest latency */
    if (len == 1) {
        send_last(bytes[0]);
    } else {
        UDR1 = bytes[0];
        UCSR1B = (uint8_t)(UCSRB_IDLE | (1u << UDRIE1));
    }
}

void uart_bus_extend(uint8_t ready)
{
    BARRIER(); /* the bytes before the count that publishes them */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_ready = ready;
        if (tx_pos != tx_len) /* the UDRE ISR may have parked: wake it */
            UCSR1B = (uint8_t)(UCSRB_IDLE | (1u << UDRIE1));
    }
}

bool uart_bus_take_sent(void)
{
    bool s;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        s = tx_sent;
        tx_sent = false;
    }
    return s;
}

bool uart_bus_getc(uint8_t *c)
{
    uint8_t tail = rx_tail;
    if (tail == rx_head)
        return false;
    BARRIER();
    *c = rx_buf[tail & (RX_SIZE - 1u)];
    rx_tail = (uint8_t)(tail + 1u);
    return true;
}
