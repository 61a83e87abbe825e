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

/* USART1_UDRE_vect, one interrupt per bus byte (about 90 000 a second at
 * 1 Mbps): the largest single load on the CPU, so it is written out, about 60
 * cycles where the compiler's version saved nine registers and RAMPZ. A naked
 * C ISR would defeat -fstack-usage, so the handler is emitted into its own
 * section from this asm statement, which is never executed (make size counts
 * its pushes from the disassembly). The same steps in C:
 *     BUSY on; i = tx_pos;
 *     if (i == tx_ready) { UCSR1B = UCSRB_IDLE; return; }  // parked
 *     c = tx_bytes[i++]; tx_pos = i;
 *     if (i == tx_len) send_last(c); else UDR1 = c;
 * Feeding the line needs no main-loop pass, so it does not wake the loop. */
__attribute__((used)) static void udre_isr_text(void)
{
    __asm__ __volatile__(
        ".pushsection .text.__vector_31,\"ax\",@progbits\n\t"
        ".global __vector_31\n"
        "__vector_31:\n\t"
        "sbi %[busy_io], %[busy_bit]\n\t"
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds r24, %[pos]\n\t"
        "lds r25, %[ready]\n\t"
        "cp r24, r25\n\t"
        "breq 2f\n\t"
        "lds r30, %[bytes]\n\t"
        "lds r31, %[bytes]+1\n\t"
        "add r30, r24\n\t"
        "brcc 1f\n\t"
        "inc r31\n"
        "1:\tld r25, Z\n\t"
        "inc r24\n\t"
        "sts %[pos], r24\n\t"
        "lds r30, %[len]\n\t"
        "cp r24, r30\n\t"
        "breq 3f\n\t"
        "sts %[udr], r25\n\t"
        "rjmp 4f\n"
        "2:\tldi r24, %[idle]\n\t"
        "sts %[ucsrb], r24\n\t"
        "rjmp 4f\n"
        "3:\tldi r24, %[txc_u2x]\n\t" /* send_last() */
        "sts %[ucsra], r24\n\t"
        "sts %[udr], r25\n\t"
        "ldi r24, %[idle_txcie]\n\t"
        "sts %[ucsrb], r24\n"
        "4:\tpop r31\n\t"
        "pop r30\n\t"
        "pop r25\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n\t"
        ".popsection"
        :
        : [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT),
          [pos] "i"(&tx_pos), [ready] "i"(&tx_ready), [len] "i"(&tx_len), [bytes] "i"(&tx_bytes),
          [udr] "n"(_SFR_MEM_ADDR(UDR1)), [ucsra] "n"(_SFR_MEM_ADDR(UCSR1A)),
          [ucsrb] "n"(_SFR_MEM_ADDR(UCSR1B)), [idle] "M"(UCSRB_IDLE),
          [txc_u2x] "M"((1u << TXC1) | (1u << U2X1)), [idle_txcie] "M"(UCSRB_IDLE | (1u << TXCIE1)));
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
