#include "uart_host.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "config.h"
#include "idle.h"
#include "isr_asm.h"
#include "pins.h"

/* The datasheet's recommended maximum receiver error for 8N1 (D = 8 data
 * bits, no parity): 2.0 % at 16x sampling (U2X = 0), 1.5 % at 8x (U2X = 1),
 * in hundredths of a per cent here. U2X = 0 is chosen whenever its rate is within 2.0 %: 16
 * samples a bit tolerate more noise and clock error (250k, 500k and 1M are
 * exact at 16 MHz); U2X = 1 only where it is the closer fit (57600: -0.8 %),
 * or the only one (2 Mbit/s). A rate within neither needs
 * HS_HOST_BAUD_INEXACT_OK (make HOST_BAUD_INEXACT=1); 115200 is -3.5 % at
 * U2X = 0, +2.1 % at U2X = 1. */
#define ERR_MAX_X16 200
#define ERR_MAX_X8 150
#define UBRR_FOR(div) ((F_CPU + (div) / 2u * HS_HOST_BAUD) / ((div) * HS_HOST_BAUD) - 1u)
#define REAL_FOR(div, ubrr) (F_CPU / ((div) * ((ubrr) + 1u)))
#define ERR_BP(real) /* only in #if, whose arithmetic is 64-bit */ \
    ((real) > HS_HOST_BAUD ? ((real) - HS_HOST_BAUD) * 10000 / HS_HOST_BAUD : (HS_HOST_BAUD - (real)) * 10000 / HS_HOST_BAUD)
#if F_CPU >= 16u * HS_HOST_BAUD && ERR_BP(REAL_FOR(16u, UBRR_FOR(16u))) <= ERR_MAX_X16
#define HOST_U2X 0
#define HOST_UBRR UBRR_FOR(16u)
#elif ERR_BP(REAL_FOR(8u, UBRR_FOR(8u))) <= ERR_MAX_X8
#define HOST_U2X 1
#define HOST_UBRR UBRR_FOR(8u)
#elif defined(HS_HOST_BAUD_INEXACT_OK)
#define HOST_U2X 1 /* an explicit opt-in: the closer fit at 16 MHz for the usual inexact rates */
#define HOST_UBRR UBRR_FOR(8u)
#else
#error "HS_HOST_BAUD is outside the datasheet's recommended receiver error at this F_CPU (2.0 % with U2X=0, 1.5 % with U2X=1); make HOST_BAUD_INEXACT=1 to accept it"
#endif
#if HS_HOST_BAUD > HS_HOST_BAUD_MAX
#error "HS_HOST_BAUD is above HS_HOST_BAUD_MAX (config.h): the firmware cannot sustain a host line that fast"
#endif
#if HOST_UBRR > 4095u
#error "HS_HOST_BAUD needs a UBRR0 above 12 bits: too slow for this F_CPU"
#endif

/* Free-running 8-bit indices, power-of-two rings: count = head - tail.
 * Each index has one writer (ISR or main), and a byte read is atomic. */
#define RX_SIZE HS_HOST_RX_RING
#define TX_SIZE HS_HOST_TX_RING
#if RX_SIZE > 128u || (RX_SIZE & (RX_SIZE - 1u)) || TX_SIZE > 128u || (TX_SIZE & (TX_SIZE - 1u))
#error "host rings must be powers of two up to 128"
#endif
uint8_t uart_host_rx_buf[RX_SIZE];
volatile uint8_t uart_host_rx_head, uart_host_rx_tail;
volatile uint8_t uart_host_rx_wake_head = HS_HOST_RX_WAKE_BYTES;
#define rx_buf uart_host_rx_buf
#define rx_head uart_host_rx_head
#define rx_tail uart_host_rx_tail
static volatile uint8_t rx_overruns;
static uint8_t rx_overruns_seen;
static uint8_t tx_buf[TX_SIZE];
/* Keeps buffer accesses on the right side of the index that publishes them. */
#define BARRIER() __asm__ __volatile__("" ::: "memory")
static volatile uint8_t tx_head, tx_tail;

/* USART0_RX_vect, one interrupt per host byte (up to 90 000 a second at
 * 1 Mbps), written out like the bus UDRE handler (uart_bus.c says why it is an
 * asm statement): about 40 cycles where the compiler's took 85. It wakes the
 * loop for a delimiter (a frame may be complete) or for the byte at
 * uart_host_rx_wake_head (uart_host.h), so that the decoder takes runs of
 * bytes. In C:
 *     BUSY on; status = UCSR0A; c = UDR0;  // flags first: they belong to c
 *     if (status & (1 << DOR0)) rx_overruns++;
 *     if (rx_head - rx_tail == RX_SIZE) { rx_overruns++; idle_woken = 1; return; }
 *     rx_buf[rx_head & (RX_SIZE - 1)] = c; rx_head++;
 *     if (c == 0 || (int8_t)(rx_head - uart_host_rx_wake_head) >= 0) idle_woken = 1; */
__attribute__((used)) static void rx_isr_text(void)
{
    __asm__ __volatile__(
        ISR_VECTOR(HS_HOST_RX_VECTOR)
        ISR_SAVE
        "in r30, %[ucsra]\n\t"
        "in r3, %[udr]\n\t"
        "sbrc r30, %[dor]\n\t"
        "rjmp 3f\n"
        "1:\tlds r30, %[head]\n\t"
        "lds r31, %[tail]\n\t"
        "sub r31, r30\n\t" /* tail - head: -size when full */
        "cpi r31, lo8(-(%[size]))\n\t"
        "breq 4f\n\t"
        "mov r31, r30\n\t" /* head published first: nothing runs before the byte is in */
        "inc r31\n\t"
        "sts %[head], r31\n\t"
        "andi r30, %[mask]\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "st Z, r3\n\t"
        "tst r3\n\t" /* a delimiter wakes the loop */
        "breq 5f\n\t"
        "lds r30, %[head]\n\t" /* ... and so does the byte at wake_head, or past it */
        "lds r31, %[wake_head]\n\t"
        "sub r30, r31\n\t"
        "brmi 2f\n"
        "5:\tldi r30, 1\n\t"
        "sts %[woken], r30\n"
        "2:\t" ISR_RESTORE
        "3:\tlds r30, %[ovr]\n\t" /* hardware overrun: count it, keep the byte */
        "inc r30\n\t"
        "sts %[ovr], r30\n\t"
        "rjmp 1b\n"
        "4:\tlds r30, %[ovr]\n\t" /* ring full: count it, drop the byte, wake */
        "inc r30\n\t"
        "sts %[ovr], r30\n\t"
        "rjmp 5b\n\t"
        ".popsection"
        :
        : [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT), [woken] "i"(&idle_woken),
          [ucsra] "I"(_SFR_IO_ADDR(UCSR0A)), [udr] "I"(_SFR_IO_ADDR(UDR0)), [dor] "I"(DOR0),
          [head] "i"(&rx_head), [tail] "i"(&rx_tail), [ovr] "i"(&rx_overruns), [buf] "i"(rx_buf),
          [size] "M"(RX_SIZE), [mask] "M"(RX_SIZE - 1u), [wake_head] "i"(&uart_host_rx_wake_head));
}

/* USART0_UDRE_vect, one interrupt per byte to the host (a TELEMETRY stream
 * is thousands of bytes a second), written out like the receiver: about 30
 * cycles where the compiler's took 70. It wakes the main loop only when the
 * ring has drained to a quarter (time to refill it from the core while the
 * rest goes out) or is empty, not for every byte: a full pass costs several
 * times the byte's own handling. In C:
 *     BUSY on; tail = tx_tail; left = tx_head - tail;
 *     if (!left) { UCSR0B &= ~(1 << UDRIE0); idle_woken = idle_event = 1; return; }
 *     UDR0 = tx_buf[tail & (TX_SIZE - 1)]; tx_tail = tail + 1;
 *     if (left == TX_SIZE / 4 + 1) idle_woken = idle_event = 1; */
__attribute__((used)) static void udre_isr_text(void)
{
    __asm__ __volatile__(
        ISR_VECTOR(HS_HOST_UDRE_VECTOR)
        ISR_SAVE
        "lds r3, %[tail]\n\t"
        "lds r30, %[head]\n\t"
        "sub r30, r3\n\t" /* left */
        "breq 2f\n\t"
        "cpi r30, %[quarter]\n\t" /* decided now; the branches each send the byte */
        "breq 5f\n\t"
        "mov r30, r3\n\t"
        "andi r30, %[mask]\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "ld r30, Z\n\t"
        "out %[udr], r30\n\t"
        "inc r3\n\t"
        "sts %[tail], r3\n"
        "3:\t" ISR_RESTORE
        "5:\tmov r30, r3\n\t" /* the same, then wake: a quarter left */
        "andi r30, %[mask]\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "ld r30, Z\n\t"
        "out %[udr], r30\n\t"
        "inc r3\n\t"
        "sts %[tail], r3\n"
        "1:\tldi r30, 1\n\t"
        "sts %[woken], r30\n\t"
        "sts %[event], r30\n\t"
        "rjmp 3b\n"
        "2:\tcbi %[ucsrb], %[udrie]\n\t" /* empty: transmitter idle, loop refills */
        "rjmp 1b\n\t"
        ".popsection"
        :
        : [busy_io] "I"(_SFR_IO_ADDR(HS_BUSY_PORT)), [busy_bit] "I"(HS_BUSY_BIT), [woken] "i"(&idle_woken),
          [event] "i"(&idle_event), [udr] "I"(_SFR_IO_ADDR(UDR0)), [ucsrb] "I"(_SFR_IO_ADDR(UCSR0B)),
          [udrie] "I"(UDRIE0), [head] "i"(&tx_head), [tail] "i"(&tx_tail), [buf] "i"(tx_buf),
          [mask] "M"(TX_SIZE - 1u), [quarter] "M"(TX_SIZE / 4u + 1u));
}

void uart_host_init(void)
{
    /* UBRRH, U2X and UCSRC before UBRRL: simavr derives its timing on the UBRRL write */
    UBRR0H = (uint8_t)(HOST_UBRR >> 8);
    UCSR0A = (uint8_t)(HOST_U2X << U2X0);
    UCSR0C = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00)); /* 8N1, asynchronous */
    UBRR0L = (uint8_t)HOST_UBRR;
    UCSR0B = (uint8_t)((1u << RXCIE0) | (1u << RXEN0) | (1u << TXEN0));
}

uint8_t uart_host_take_overruns(void)
{
    uint8_t now = rx_overruns;
    uint8_t n = (uint8_t)(now - rx_overruns_seen);
    rx_overruns_seen = now;
    return n;
}

uint8_t uart_host_tx_space(uint8_t **out)
{
    uint8_t head = tx_head;
    uint8_t free = (uint8_t)(TX_SIZE - (uint8_t)(head - tx_tail));
    uint8_t at = head & (TX_SIZE - 1u);
    uint8_t to_end = (uint8_t)(TX_SIZE - at);
    *out = &tx_buf[at];
    return free < to_end ? free : to_end;
}

void uart_host_tx_commit(uint8_t n)
{
    if (n == 0)
        return;
    BARRIER();
    tx_head = (uint8_t)(tx_head + n);
    UCSR0B |= (uint8_t)(1u << UDRIE0); /* sbi: UCSR0B is in low I/O space */
}
