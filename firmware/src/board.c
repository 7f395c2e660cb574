/* fjedr_board: the motor-controller board of a one-joint FJEDR rig, on an ATmega328P at 16 MHz
 * (Arduino Uno or Nano), speaking the protocol of fjedr_ros/rig/protocol.py to hardware_bridge.
 *
 * Pins (docs/firmware.md has the wiring):
 *   PB1 (D9,  OC1A)  PWM forward  -> H-bridge RPWM (BTS7960) or IN1 (L298N)
 *   PB2 (D10, OC1B)  PWM reverse  -> H-bridge LPWM (BTS7960) or IN2 (L298N)
 *   PD7 (D7)         driver enable -> R_EN + L_EN (BTS7960) or ENA (L298N); low until a HELLO
 *   PD2 (D2)         amplifier fault input, active low (internal pull-up)
 *   ADC0 (A0)        joint potentiometer wiper;  ADC1 (A1) motor potentiometer wiper (gearbox output)
 *   PD0/PD1          UART to the host, 115200 bit/s 8N1
 *
 * Timing: Timer1 makes 16 kHz PWM (fast PWM, TOP 999: duty full scale 1000, 12 mV steps at 12 V);
 * Timer0 counts microseconds (4 us ticks); the ADC converts without pause, its interrupt summing 16
 * conversions per channel, so a SAMPLE_REQUEST is answered at once with the last 12-bit value
 * (oversampling by 4^2 and decimation, Atmel AVR121); a frame that comes before the first such
 * value is made (3.4 ms after a reset) waits for it, so that no SAMPLE reports a reading never
 * made. The UART is interrupt-driven into bounded ring
 * buffers; the main loop parses, acts, keeps the protocol's watchdog and sleeps until the next
 * interrupt. Integer arithmetic, no heap. The chip's own watchdog (60 ms) resets a hung loop, and
 * a reset leaves every driver pin low: the bridge's HELLO starts a new session. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "frames.h"

#ifndef F_CPU
#error "F_CPU must be set (16000000UL for an Uno)"
#endif

#define DUTY_FULL_SCALE 1000
#define PWM_TOP (DUTY_FULL_SCALE - 1)
#define ADC_BITS 12
#define OVERSAMPLE 16
#define ADC_INPUTS (2 * FJEDR_CHANNELS)     /* joint 2i, motor 2i+1 (docs/hardware.md) */
#define BAUD 115200UL
#define UBRR_VALUE ((F_CPU / (8UL * BAUD)) - 1)   /* U2X: 16 -> 117647 bit/s, -2.1 %, as an Uno's */

#define RX_SIZE 64          /* powers of two: the index wraps by mask */
#define TX_SIZE 64

/* -- the UART ---------------------------------------------------------------------------------- */
static volatile uint8_t rx_buf[RX_SIZE], rx_head, rx_tail, rx_lost;
static volatile uint8_t tx_buf[TX_SIZE], tx_head, tx_tail;

ISR(USART_RX_vect)
{
    uint8_t errors = UCSR0A & (_BV(FE0) | _BV(DOR0));
    uint8_t byte = UDR0;
    uint8_t next = (rx_head + 1) & (RX_SIZE - 1);
    if (errors || next == rx_tail) {
        rx_lost++;                  /* a framing error, an overrun or a full buffer: a bad frame */
        return;
    }
    rx_buf[rx_head] = byte;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= ~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (tx_tail + 1) & (TX_SIZE - 1);
}

static int16_t rx_pop(void)
{
    if (rx_tail == rx_head)
        return -1;
    uint8_t byte = rx_buf[rx_tail];
    rx_tail = (rx_tail + 1) & (RX_SIZE - 1);
    return byte;
}

static void send(const uint8_t *data, uint8_t n)
{
    while (n--) {
        uint8_t next = (tx_head + 1) & (TX_SIZE - 1);
        while (next == tx_tail)
            ;                       /* full: the UDRE interrupt drains it (a reply is 19 bytes of 64) */
        tx_buf[tx_head] = *data++;
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
}

/* -- time -------------------------------------------------------------------------------------- */
static volatile uint32_t t0_overflows;

ISR(TIMER0_OVF_vect)
{
    t0_overflows++;
}

static uint32_t micros(void)
{
    uint32_t overflows;
    uint8_t ticks;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        overflows = t0_overflows;
        ticks = TCNT0;
        if ((TIFR0 & _BV(TOV0)) && ticks < 255)
            overflows++;            /* it overflowed after the interrupts were stopped */
    }
    return ((overflows << 8) + ticks) * 4u;
}

/* -- the ADC ----------------------------------------------------------------------------------- */
static volatile uint16_t adc_latest[ADC_INPUTS];
static uint16_t adc_sum[ADC_INPUTS];
static uint8_t adc_count, adc_input;
/* set once the first 16 conversions of every input are in (3.4 ms after a reset): until then
 * adc_latest holds no reading, and a SAMPLE would report 0 counts, an angle the rig is not at */
static volatile uint8_t adc_ready;

ISR(ADC_vect)
{
    adc_sum[adc_input] += ADC;
    if (adc_input == ADC_INPUTS - 1 && ++adc_count == OVERSAMPLE) {
        for (uint8_t i = 0; i < ADC_INPUTS; i++) {
            adc_latest[i] = adc_sum[i] >> 2;        /* 16 x 10 bits, 4 x too many: 12 bits */
            adc_sum[i] = 0;
        }
        adc_count = 0;
        adc_ready = 1;
    }
    adc_input = adc_input + 1 == ADC_INPUTS ? 0 : adc_input + 1;
    ADMUX = _BV(REFS0) | adc_input;                 /* AVcc reference */
    ADCSRA |= _BV(ADSC);
}

static uint16_t adc_read(uint8_t input)
{
    uint16_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        v = adc_latest[input];
    }
    return v;
}

/* -- the H-bridge ------------------------------------------------------------------------------ */
static uint8_t amplifier_fault(void)
{
    return !(PIND & _BV(PD2));
}

/* Drive duty d (|d| <= full scale) on the two PWM pins; 0: both pins held low, not a 1-clock
 * pulse (a fast-PWM compare at 0 still gives one). */
static void apply_duty(int16_t d)
{
    /* high for OCR1x + 1 of TOP + 1 clocks: OCR1x = |d| - 1 gives |d| / full scale exactly */
    if (d > 0) {
        TCCR1A &= ~_BV(COM1B1);
        OCR1B = 0;
        OCR1A = (uint16_t)(d - 1);
        TCCR1A |= _BV(COM1A1);
    } else if (d < 0) {
        TCCR1A &= ~_BV(COM1A1);
        OCR1A = 0;
        OCR1B = (uint16_t)(-d - 1);
        TCCR1A |= _BV(COM1B1);
    } else {
        TCCR1A &= ~(_BV(COM1A1) | _BV(COM1B1));
        OCR1A = 0;
        OCR1B = 0;
    }
}

/* The duty the hardware applies, read back from its registers: what a SAMPLE reports. */
static int16_t applied_duty(void)
{
    if (TCCR1A & _BV(COM1A1))
        return (int16_t)(OCR1A + 1);
    if (TCCR1A & _BV(COM1B1))
        return -(int16_t)(OCR1B + 1);
    return 0;
}

/* -- the protocol ------------------------------------------------------------------------------ */
static reader_t reader;
static uint8_t flags;               /* latched until the SAMPLE that reports them */
static uint8_t armed;               /* a nonzero duty may be applied: the watchdog runs */
static uint8_t have_seq;
static uint16_t last_duty_seq;
static uint32_t watchdog_us = 100000;
static uint32_t last_duty_us;

static uint16_t le16(const uint8_t *p)
{
    return (uint16_t)p[0] | ((uint16_t)p[1] << 8);
}

static void put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void reply(uint8_t kind, uint16_t seq, const uint8_t *payload, uint8_t length)
{
    uint8_t out[BOARD_FRAME_MAX];
    send(out, frame_encode(out, kind, seq, payload, length));
}

static void on_hello(const frame_t *f)
{
    uint16_t ms = le16(f->payload);
    if (ms == 0) {
        flags |= FLAG_BAD_FRAME;    /* the protocol's 1..65535 */
        return;
    }
    watchdog_us = (uint32_t)ms * 1000u;
    have_seq = 0;                   /* a new host session */
    armed = 0;
    apply_duty(0);
    PORTD |= _BV(PD7);
    uint8_t p[7] = {FJEDR_PROTOCOL_VERSION, FJEDR_CHANNELS, ADC_BITS, 0, 0, 0, 0};
    put16(p + 3, DUTY_FULL_SCALE);
    put16(p + 5, ms);
    reply(HELLO_REPLY, 0, p, sizeof p);
}

static void on_sample_request(const frame_t *f)
{
    uint8_t p[SAMPLE_PAYLOAD];
    for (uint8_t i = 0; i < FJEDR_CHANNELS; i++) {
        put16(p + 6 * i, adc_read(2 * i + 1));      /* motor */
        put16(p + 6 * i + 2, adc_read(2 * i));      /* joint */
        put16(p + 6 * i + 4, (uint16_t)applied_duty());
    }
    if (amplifier_fault())
        flags |= FLAG_AMPLIFIER;
    uint32_t now = micros();
    uint8_t *tail = p + 6 * FJEDR_CHANNELS;
    tail[0] = flags;
    put16(tail + 1, (uint16_t)now);
    put16(tail + 3, (uint16_t)(now >> 16));
    flags = 0;
    reply(SAMPLE, f->seq, p, sizeof p);
}

static void on_duty(const frame_t *f)
{
    int16_t d = (int16_t)le16(f->payload);
    if (have_seq && !seq_newer(f->seq, last_duty_seq)) {
        flags |= FLAG_BAD_SEQUENCE;
        return;
    }
    int32_t magnitude = d < 0 ? -(int32_t)d : d;
    if (magnitude > DUTY_FULL_SCALE) {
        flags |= FLAG_DUTY_RANGE;
        return;
    }
    have_seq = 1;
    last_duty_seq = f->seq;
    last_duty_us = micros();
    armed = 1;
    apply_duty(amplifier_fault() ? 0 : d);
}

static void handle(const frame_t *f)
{
    switch (f->kind) {
    case HELLO: on_hello(f); break;
    case SAMPLE_REQUEST: on_sample_request(f); break;
    case DUTY: on_duty(f); break;
    case STOP: apply_duty(0); armed = 0; break;
    }
}

static void keep_watch(void)
{
    if (armed && micros() - last_duty_us > watchdog_us) {
        apply_duty(0);
        armed = 0;
        flags |= FLAG_WATCHDOG;
    }
    if (amplifier_fault()) {
        flags |= FLAG_AMPLIFIER;
        apply_duty(0);
    }
    if (rx_lost || reader.skipped) {
        flags |= FLAG_BAD_FRAME;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            rx_lost = 0;
        }
        reader.skipped = 0;
    }
}

/* -- start ------------------------------------------------------------------------------------- */
static void setup(void)
{
    MCUSR = 0;
    wdt_disable();                  /* after a watchdog reset it would still run, at 16 ms */
    DDRB = _BV(PB1) | _BV(PB2);     /* PWM pins low until Timer1 drives them */
    PORTB = 0;
    DDRD = _BV(PD7);                /* driver disabled until a HELLO */
    PORTD = _BV(PD2);               /* pull-up on the fault input */

    ICR1 = PWM_TOP;                 /* fast PWM, mode 14, no prescaler: 16 kHz */
    TCCR1A = _BV(WGM11);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10);
    apply_duty(0);

    TCCR0A = 0;                     /* normal mode, /64: 4 us ticks */
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(TOIE0);

    /* U2X and the frame format before the rate: the order does not matter to the chip, but
     * simavr computes the line's byte time when UBRR0L is written, from the U2X it sees then */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UBRR0 = UBRR_VALUE;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);

    ADMUX = _BV(REFS0);             /* input 0 first */
    DIDR0 = (1 << ADC_INPUTS) - 1;  /* digital input buffers off on the analog pins */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0) | _BV(ADSC);  /* 125 kHz */

    set_sleep_mode(SLEEP_MODE_IDLE);
    wdt_enable(WDTO_60MS);
    sei();
}

int main(void)
{
    setup();
    for (;;) {
        wdt_reset();
        int16_t byte;
        frame_t frame;
        /* nothing is answered before the first reading is made: a frame that came sooner (a
         * host that did not wait after a reset) waits in the ring buffer until then */
        while (adc_ready && (byte = rx_pop()) >= 0) {
            reader_push(&reader, (uint8_t)byte);
            while (reader_take(&reader, &frame))
                handle(&frame);
        }
        keep_watch();
        cli();
        if (rx_tail == rx_head || !adc_ready) {   /* nothing to do: sleep until an interrupt */
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
