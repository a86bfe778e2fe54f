# Build configuration of the pnlk core for the AMD tool flows, read from the environment.
#
# The same rules as hls/pnlk_config.h and pnlk.hls.HlsConfig (tests/test_hls_tcl.py checks that
# both give the same -D flags). Sourced by hls/run_hls.tcl and board/build_board.tcl.
#
#   PNLK_W     word width W, 16..32                          (default 32)
#   PNLK_F     fraction bits F, 0..W-2                       (default W/2 - 1)
#   PNLK_DIMS  widths D_0..D_L, D_0 = 3, split by - , or ' ' (default 3-64-64-64-128-1024)
#   PNLK_PAR   multipliers B_1..B_L                          (default: balanced, see below)

proc pnlk_env {name default} {
    if {[info exists ::env($name)] && [string trim $::env($name)] ne ""} {
        return [string trim $::env($name)]
    }
    return $default
}

proc pnlk_int_list {what text} {
    set out {}
    foreach item [split $text "-, \t"] {
        if {$item eq ""} continue
        if {![string is integer -strict $item] || $item < 1} {
            error "pnlk: $what must be positive integers, got '$text'"
        }
        lappend out [expr {int($item)}]
    }
    return $out
}

# As pnlk.hls.default_par: the widest layer gets at most 128 lanes; every layer gets as many
# lanes as keep D_{l-1} * D_l / B_l at or above that stage's cycles per point. B_l divides D_l,
# and a hidden layer has B_l <= D_{l-1}.
proc pnlk_default_par {dims} {
    set n [expr {[llength $dims] - 1}]
    set most 0
    for {set l 0} {$l < $n} {incr l} {
        set macs [expr {[lindex $dims $l] * [lindex $dims [expr {$l + 1}]]}]
        if {$macs > $most} { set most $macs }
    }
    set target [expr {max(1, $most / 128)}]
    set par {}
    for {set l 0} {$l < $n} {incr l} {
        set din [lindex $dims $l]
        set dout [lindex $dims [expr {$l + 1}]]
        set limit [expr {$l == $n - 1 ? $dout : min($dout, $din)}]
        set best 1
        for {set b 1} {$b <= $limit} {incr b} {
            if {$dout % $b == 0 && ($din * $dout) / $b >= $target} { set best $b }
        }
        lappend par $best
    }
    return $par
}

# A dict: W F L dims par name defines rtl_dims rtl_par
proc pnlk_config {} {
    set w [pnlk_env PNLK_W 32]
    if {![string is integer -strict $w] || $w < 16 || $w > 32} {
        error "pnlk: PNLK_W=$w must be 16..32"
    }
    set f [pnlk_env PNLK_F [expr {$w / 2 - 1}]]
    if {![string is integer -strict $f] || $f < 0 || $f > $w - 2} {
        error "pnlk: PNLK_F=$f must be 0..W-2 = [expr {$w - 2}]"
    }
    set dims [pnlk_int_list PNLK_DIMS [pnlk_env PNLK_DIMS "3-64-64-64-128-1024"]]
    set n [expr {[llength $dims] - 1}]
    if {[lindex $dims 0] != 3 || $n < 1 || $n > 8} {
        error "pnlk: PNLK_DIMS must be 3, D_1, ..., D_L with 1 <= L <= 8, got '$dims'"
    }
    set par [pnlk_env PNLK_PAR ""]
    if {$par eq ""} {
        set par [pnlk_default_par $dims]
    } else {
        set par [pnlk_int_list PNLK_PAR $par]
    }
    if {[llength $par] != $n} {
        error "pnlk: PNLK_PAR needs one multiplier count per layer ($n), got '$par'"
    }
    for {set l 1} {$l <= $n} {incr l} {
        set din [lindex $dims [expr {$l - 1}]]
        set dout [lindex $dims $l]
        set b [lindex $par [expr {$l - 1}]]
        if {$dout % $b != 0} { error "pnlk: layer $l: B=$b must divide D_$l=$dout" }
        if {$l < $n && $b > $din} {
            error "pnlk: hidden layer $l: B=$b must not exceed D_[expr {$l - 1}]=$din"
        }
    }

    set defines [list "-DPNLK_W=$w" "-DPNLK_F=$f" "-DPNLK_L=$n"]
    for {set l 1} {$l <= $n} {incr l} { lappend defines "-DPNLK_D$l=[lindex $dims $l]" }
    for {set l 1} {$l <= $n} {incr l} { lappend defines "-DPNLK_B$l=[lindex $par [expr {$l - 1}]]" }

    # The RTL core's packed parameters: 16 bits per entry, D_0 / B_1 in the least significant.
    set rtl_dims ""
    for {set i 8} {$i >= 0} {incr i -1} {
        append rtl_dims [format %04X [expr {$i <= $n ? [lindex $dims $i] : 0}]]
    }
    set rtl_par ""
    for {set i 7} {$i >= 0} {incr i -1} {
        append rtl_par [format %04X [expr {$i < $n ? [lindex $par $i] : 0}]]
    }

    set name "w${w}f${f}_[join $dims -]_b[join $par -]"
    return [dict create W $w F $f L $n dims $dims par $par name $name defines $defines \
                rtl_dims "144'h$rtl_dims" rtl_par "128'h$rtl_par"]
}
