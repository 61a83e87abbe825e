#include "uart_bus.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/delay_basic.h>

#include "bus_timer.h"
#include "config.h"
#include "hs_proto.h"
#include "idle.h"
#include "isr_asm.h"
#include "pins.h"

#if F_CPU != 16000000UL
#error "UBRR1 = Dynamixel baud value holds only at 16 MHz with U2X"
#endif

#define UCSRB_IDLE ((1u << RXCIE1) | (1u << RXEN1) | (1u << TXEN1))
#define BARRIER() __asm__ __volatile__("" ::: "memory")

#define RX_SIZE HS_BUS_RX_RING
#if RX_SIZE > 128u || (RX_SIZE & (RX_SIZE - 1u))
#error "HS_BUS_RX_RING must be a power of two up to 128"
#endif
uint8_t uart_bus_rx_buf[RX_SIZE];
volatile uint8_t uart_bus_rx_head, uart_bus_rx_tail;
#define rx_buf uart_bus_rx_buf
#define rx_head uart_bus_rx_head
#define rx_tail uart_bus_rx_tail
/* Free-running counts written only by the RX ISR; the main loop takes differences. */
static volatile uint8_t rx_framing, rx_overruns;
static uint8_t rx_framing_seen, rx_overruns_seen;
/* Bytes received since the last packet was sent, and the count at which the
 * main loop is woken: the expected reply's length, so a reply costs one pass
 * instead of one per byte; every byte beyond it (a stray, a longer packet)
 * wakes it too. A shorter reply is handled at the timeout's pass. */
volatile uint8_t uart_bus_rx_n;
#define rx_count uart_bus_rx_n
static volatile uint8_t rx_wake_at = 1;
/* Timer1's low byte when the newest byte was stored: the reply timer runs
 * from the request's TXC, so the loop can tell how long the line has been
 * idle since a reply's last byte (uart_bus_idle_counts). */
static volatile uint8_t rx_last_t;

/* Transmission state. tx_bytes and tx_len are set by uart_bus_send() before
 * the interrupts that read them are enabled. The packet may still be being
 * built: the main loop publishes how many bytes exist in tx_ready (one byte,
 * so its stores and loads are atomic), after the bytes themselves (BARRIER).
 * The UDRE ISR alone advances tx_pos; it never passes tx_ready, and if it
 * catches up it parks (UDRIE off, DE still on) until uart_bus_extend(). */
static const uint8_t *tx_bytes;
static volatile uint8_t tx_pos, tx_len, tx_ready;
static volatile bool tx_expect_reply;
/* Between the last byte and its TXC the host UART's interrupts are held off,
 * so that TXC, the lowest-priority vector, finds little pending or running and
 * releases DE within a few us of the last stop bit (SPEC.md, Bus timing): the
 * host UDRE always (it only waits), the host receiver only while the bus runs
 * at 1 Mbit/s (two bus bytes at most, 22 us) and the host line is no faster
 * than 250 kbit/s (a host byte every 40 us or more: none is lost). The 1 kHz tick is not held: it drives the bus
 * deadline that ends a transaction whose TXC never comes. tx_hold: the UCSR0B
 * enables to take away for this packet; tx_held: those that were set, given
 * back by the TXC handler (or uart_bus_abort). */
static volatile uint8_t tx_hold, tx_held;
#define HOLD_ALWAYS (1u << UDRIE0)
#if HS_HOST_BAUD <= 250000UL
#define HOLD_FAST_BUS ((1u << UDRIE0) | (1u << RXCIE0))
#else /* a host byte every 20 us or less: one may come while held, and simavr's receiver keeps only one */
#define HOLD_FAST_BUS HOLD_ALWAYS
#endif
static volatile bool tx_sent;
uint8_t uart_bus_ubrr;
#define baud uart_bus_ubrr

/* The last byte: write it, then clear a TXC left from a gap within the
 * packet, then wait for its TXC. In this order no TXC can be lost or early:
 * once the byte sits in UDR1 (or the shift register), TXC can only rise after
 * it has left, which is at least a frame later, long after the clear
 * (datasheet, USART transmitter flags). The simavr harness gives a late
 * byte a whole frame as the chip does (firmware/sim/harness.c on_bus_tx). */
static inline void send_last(uint8_t c)
{
    UDR1 = c;
    UCSR1A = (uint8_t)((1u << TXC1) | (1u << U2X1));
    UCSR1B = (uint8_t)(UCSRB_IDLE | (1u << TXCIE1));
    uint8_t b0 = UCSR0B, held = (uint8_t)(b0 & tx_hold); /* called with interrupts off */
    tx_held = held;
    UCSR0B = (uint8_t)(b0 ^ held);
}

/* USART1_RX_vect, one interrupt per bus byte received (a telemetry sweep
 * receives thousands a second), written out like the UDRE handler: about
 * 40 cycles where the compiler's took 95. The status flags belong to the
 * byte in UDR1, so they are read first (datasheet: UCSR1A before UDR1). A
 * byte with a bad stop bit (FE1) is no byte of any packet: dropped, counted,
 * and the loop woken (the line is busy: the turnaround guard restarts). DOR1
 * says bytes were lost before this one, which is itself good. UPE1 cannot
 * rise: no parity. In C:
 *     BUSY on; status = UCSR1A; c = UDR1;
 *     if (DE on) return;                                      // our own echo
 *     if (status & FE1) { rx_framing++; wake; return; }
 *     if (status & DOR1) rx_overruns++;
 *     if (rx_head - rx_tail == RX_SIZE) { rx_overruns++; return; }  // the core sees a short reply
 *     rx_last_t = TCNT1L;                                     // when it came, in reply-timer counts
 *     rx_buf[rx_head++ & (RX_SIZE - 1)] = c;
 *     if (rx_count != 0xFF) rx_count++;
 *     if (rx_count >= rx_wake_at) wake;                       // wake: idle_woken = idle_event = 1 */
__attribute__((used)) static void rx_isr_text(void)
{
    __asm__ __volatile__(
        ISR_VECTOR(HS_BUS_RX_VECTOR)
        ISR_SAVE
        "lds r30, %[ucsra]\n\t"
        "lds r3, %[udr]\n\t"
        "sbic %[de_io], %[de_bit]\n\t"
        "rjmp 9f\n\t"
        "sbrc r30, %[fe]\n\t"
        "rjmp 5f\n\t"
        "sbrc r30, %[dor]\n\t"
        "rjmp 6f\n"
        "1:\tin r30, %[tcnt1l]\n\t"
        "sts %[last_t], r30\n\t"
        "lds r30, %[head]\n\t"
        "lds r31, %[tail]\n\t"
        "sub r31, r30\n\t" /* tail - head: -size when full */
        "cpi r31, lo8(-(%[size]))\n\t"
        "breq 7f\n\t"
        "mov r31, r30\n\t" /* head published first: nothing runs before the byte is in */
        "inc r31\n\t"
        "sts %[head], r31\n\t"
        "andi r30, %[mask]\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "st Z, r3\n\t"
        "lds r30, %[count]\n\t"
        "cpi r30, 0xFF\n\t"
        "breq 2f\n\t"
        "inc r30\n\t"
        "sts %[count], r30\n"
        "2:\tlds r31, %[wake_at]\n\t"
        "cp r30, r31\n\t"
        "brlo 9f\n"
        "3:\tldi r30, 1\n\t"
        "sts %[woken], r30\n\t"
        "sts %[event], r30\n"
        "9:\t" ISR_RESTORE
        "5:\tlds r30, %[framing]\n\t" /* framing error: count, drop, wake */
        "inc r30\n\t"
        "sts %[framing], r30\n\t"
        "rjmp 3b\n"
        "6:\tlds r30, %[ovr]\n\t" /* overrun before this byte: count, keep it */
        "inc r30\n\t"
        "sts %[ovr], r30\n\t"
        "rjmp 1b\n"
        "7:\tlds r30, %[ovr]\n\t" /* ring full: count, drop */
        "inc r30\n\t"
        "sts %[ovr], r30\n\t"
        "rjmp 9b\n\t"
        ".popsection"
        :
        : [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT),
          [de_io] "I"(_SFR_IO_ADDR(HS_DE_PORT)), [de_bit] "I"(HS_DE_BIT),
          [ucsra] "n"(_SFR_MEM_ADDR(UCSR1A)), [udr] "n"(_SFR_MEM_ADDR(UDR1)), [fe] "I"(FE1), [dor] "I"(DOR1),
          [head] "i"(&rx_head), [tail] "i"(&rx_tail), [buf] "i"(rx_buf), [size] "M"(RX_SIZE),
          [mask] "M"(RX_SIZE - 1u), [count] "i"(&rx_count), [wake_at] "i"(&rx_wake_at),
          [framing] "i"(&rx_framing), [ovr] "i"(&rx_overruns), [woken] "i"(&idle_woken),
          [event] "i"(&idle_event), [tcnt1l] "I"(_SFR_IO_ADDR(TCNT1L)), [last_t] "i"(&rx_last_t));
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
 *     if (i == tx_len) send_last(c); else UDR1 = c;  // send_last holds the others off
 * Feeding the line needs no main-loop pass, so it does not wake the loop. */
__attribute__((used)) static void udre_isr_text(void)
{
    __asm__ __volatile__(
        ISR_VECTOR(HS_BUS_UDRE_VECTOR)
        ISR_SAVE
        "lds r3, %[pos]\n\t"
        "lds r30, %[ready]\n\t"
        "cp r3, r30\n\t"
        "breq 2f\n\t"
        "lds r30, %[bytes]\n\t"
        "lds r31, %[bytes]+1\n\t"
        "add r30, r3\n\t"
        "brcc 1f\n\t"
        "inc r31\n"
        "1:\tld r30, Z\n\t"
        "inc r3\n\t"
        "sts %[pos], r3\n\t"
        "lds r31, %[len]\n\t"
        "cp r3, r31\n\t"
        "breq 3f\n\t"
        "sts %[udr], r30\n"
        "4:\t" ISR_RESTORE
        "2:\tldi r30, %[idle]\n\t"
        "sts %[ucsrb], r30\n\t"
        "rjmp 4b\n"
        "3:\tsts %[udr], r30\n\t" /* send_last() */
        "ldi r30, %[txc_u2x]\n\t"
        "sts %[ucsra], r30\n\t"
        "ldi r30, %[idle_txcie]\n\t"
        "sts %[ucsrb], r30\n\t"
        "in r3, %[ucsr0b]\n\t"
        "lds r31, %[hold]\n\t"
        "and r31, r3\n\t"
        "sts %[held], r31\n\t"
        "eor r3, r31\n\t"
        "out %[ucsr0b], r3\n\t"
        "rjmp 4b\n\t"
        ".popsection"
        :
        : [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT),
          [pos] "i"(&tx_pos), [ready] "i"(&tx_ready), [len] "i"(&tx_len), [bytes] "i"(&tx_bytes),
          [udr] "n"(_SFR_MEM_ADDR(UDR1)), [ucsra] "n"(_SFR_MEM_ADDR(UCSR1A)),
          [ucsrb] "n"(_SFR_MEM_ADDR(UCSR1B)), [idle] "M"(UCSRB_IDLE),
          [txc_u2x] "M"((1u << TXC1) | (1u << U2X1)), [idle_txcie] "M"(UCSRB_IDLE | (1u << TXCIE1)),
          [ucsr0b] "I"(_SFR_IO_ADDR(UCSR0B)), [hold] "i"(&tx_hold), [held] "i"(&tx_held));
}

/* USART1_TX_vect (TXC: the last stop bit has left). Its first instruction
 * releases the driver, before any register is saved, so the line is free as
 * early as the chip allows; then it starts the reply timeout armed by
 * uart_bus_send() or reports the end. Written out for that first
 * instruction (the compiler's prologue comes before any C statement). In C:
 *     DE off; BUSY on; UCSR0B |= tx_held; UCSR1B = UCSRB_IDLE;
 *     if (tx_expect_reply) { TCNT1 = 0; SFIOR |= PSR321; TCCR1B = BUS_TIMER_RUN; }
 *     else { tx_sent = true; idle_woken = idle_event = 1; }
 * A request's end needs no main-loop pass (the reply or its timer wakes it),
 * so only a packet without reply wakes the loop. */
__attribute__((used)) static void txc_isr_text(void)
{
    __asm__ __volatile__(
        ISR_VECTOR(HS_BUS_TXC_VECTOR)
        "cbi %[de_io], %[de_bit]\n\t"
        "sbi %[busy_io], %[busy_bit]\n\t"
        "in r2, __SREG__\n\t" /* isr_asm.h: r2-r5 are the handlers' own */
        "movw r4, r30\n\t"
        "in r30, %[ucsr0b]\n\t" /* the held interrupts back */
        "lds r31, %[held]\n\t"
        "or r30, r31\n\t"
        "out %[ucsr0b], r30\n\t"
        "ldi r30, %[idle]\n\t"
        "sts %[ucsrb], r30\n\t"
        "lds r30, %[expect]\n\t"
        "tst r30\n\t"
        "breq 1f\n\t"
        "clr r30\n\t"
        "out %[tcnt1h], r30\n\t" /* high byte first: it goes through TEMP */
        "out %[tcnt1l], r30\n\t"
        "in r30, %[sfior]\n\t"
        "ori r30, %[psr321]\n\t"
        "out %[sfior], r30\n\t"
        "ldi r30, %[run]\n\t"
        "out %[tccr1b], r30\n\t"
        "rjmp 2f\n"
        "1:\tldi r30, 1\n\t"
        "sts %[sent], r30\n\t"
        "sts %[woken], r30\n\t"
        "sts %[event], r30\n"
        "2:\tmovw r30, r4\n\t"
        "out __SREG__, r2\n\t"
        "reti\n\t"
        ".popsection"
        :
        : [de_io] "I"(_SFR_IO_ADDR(HS_DE_PORT)), [de_bit] "I"(HS_DE_BIT),
          [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT),
          [woken] "i"(&idle_woken), [event] "i"(&idle_event), [idle] "M"(UCSRB_IDLE),
          [ucsrb] "n"(_SFR_MEM_ADDR(UCSR1B)), [expect] "i"(&tx_expect_reply), [sent] "i"(&tx_sent),
          [tcnt1h] "I"(_SFR_IO_ADDR(TCNT1H)), [tcnt1l] "I"(_SFR_IO_ADDR(TCNT1L)),
          [sfior] "I"(_SFR_IO_ADDR(SFIOR)), [psr321] "M"(1u << PSR321),
          [run] "M"(BUS_TIMER_RUN), [tccr1b] "I"(_SFR_IO_ADDR(TCCR1B)),
          [ucsr0b] "I"(_SFR_IO_ADDR(UCSR0B)), [held] "i"(&tx_held));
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


void uart_bus_send(const uint8_t *bytes, uint8_t len, uint8_t ready, uint8_t reply_len,
                   uint32_t reply_timeout_us)
{
    bool expect_reply = reply_len != 0;
    hs_de_on();
    rx_count = 0; /* the RX interrupt is quiet while DE is on */
    if (rx_head == rx_tail) /* ... so an empty ring may restart at 0: the reply lies in one run */
        rx_head = rx_tail = 0;
    rx_wake_at = expect_reply ? reply_len : 1u;
    if (expect_reply) { /* a request: not on the motion latency path */
        /* the counts of the last timeout asked for are kept: a sweep asks
         * for the same one again and again (a 32-bit division otherwise) */
        static uint32_t for_us = 0xFFFFFFFFul;
        static uint32_t counts;
        if (reply_timeout_us != for_us) {
            counts = bus_timer_counts(reply_timeout_us);
            for_us = reply_timeout_us;
        }
        bus_timer_arm(counts);
    }
    tx_expect_reply = expect_reply;
    tx_hold = baud <= 1u ? HOLD_FAST_BUS : HOLD_ALWAYS;
    tx_sent = false;
    tx_bytes = bytes;
    tx_len = len;
    tx_ready = ready;
    tx_pos = 1;
    /* Mark on the line before the first start bit (4 cycles a count; a bit
     * lasts 8 (UBRR + 1) cycles with U2X), so every receiver starts from
     * idle. The eight volatile stores above take at least 16 cycles, a whole
     * bit at 1 Mbit/s: there the wait is theirs alone (the motion latency
     * path), at slower bauds it is added to them. */
    if (baud > 1u || HS_BUS_MARK_AFTER_DE_BITS > 1u)
        _delay_loop_2((uint16_t)(2u * (baud + 1u) * HS_BUS_MARK_AFTER_DE_BITS));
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

void uart_bus_take_errors(uint8_t *framing, uint8_t *overruns)
{
    uint8_t f = rx_framing, o = rx_overruns;
    *framing = (uint8_t)(f - rx_framing_seen);
    *overruns = (uint8_t)(o - rx_overruns_seen);
    rx_framing_seen = f;
    rx_overruns_seen = o;
}

void uart_bus_abort(void)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        hs_de_off();
        bus_timer_stop();
        /* Disabling the UART flushes its receive buffer and drops every
         * interrupt enable; a TXC that may still come is cleared with it. */
        UCSR1B = 0;
        UCSR1A = (uint8_t)((1u << TXC1) | (1u << U2X1));
        tx_pos = tx_len;
        tx_sent = false;
        rx_tail = rx_head;
        UCSR1B = UCSRB_IDLE;
        UCSR0B |= tx_held; /* what the lost TXC would have given back */
        tx_held = 0;
    }
}

uint8_t uart_bus_idle_counts(void)
{
    return (uint8_t)(TCNT1L - rx_last_t);
}
