//! Declaration macros of proppant, re-exported by the framework as `proppant::params` and
//! `proppant::closure`; see the framework's `params` module for what they generate and
//! docs/extending.md for how a closure is written with them.
//!
//! - `#[params]` on a struct: every field is declared once, with `#[param(default = EXPR,
//!   unit = "...", min | max | above | below = NUMBER, required)]` and its doc comment, or marked
//!   `#[state]` (precomputed data, not read from the scene). From that one declaration follow the
//!   serde derive (unknown keys denied, each default applied), `Default` (when nothing is
//!   required), and the parameter table of `proppant::params::Params` that validation, `list` and
//!   the generated docs read.
//! - `#[closure(tag = "...", summary = "...", alias = "...")]` on `impl Trait for Type`: registers
//!   the implementation under its tag with typetag (scene deserialisation) and with the
//!   framework's registry (listing, did-you-mean, docs); the tag is written nowhere else.

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as Tokens};
use quote::{format_ident, quote};
use syn::parse::Parser;
use syn::punctuated::Punctuated;
use syn::{
    Attribute, Expr, ExprLit, Fields, ItemImpl, ItemStruct, Lit, LitStr, Meta, Token, Type,
    parse_macro_input,
};

/// Declares a closure's (or a scene section's) parameters; see the crate docs.
#[proc_macro_attribute]
pub fn params(attr: TokenStream, item: TokenStream) -> TokenStream {
    if !attr.is_empty() {
        return syn::Error::new(Span::call_site(), "#[params] takes no arguments")
            .to_compile_error()
            .into();
    }
    let item = parse_macro_input!(item as ItemStruct);
    match expand_params(item) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// Registers a closure implementation under its tag; see the crate docs.
#[proc_macro_attribute]
pub fn closure(attr: TokenStream, item: TokenStream) -> TokenStream {
    let args = match Punctuated::<Meta, Token![,]>::parse_terminated.parse(attr) {
        Ok(a) => a,
        Err(e) => return e.to_compile_error().into(),
    };
    let item = parse_macro_input!(item as ItemImpl);
    match expand_closure(args, item) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// The text of the doc comments in `attrs`, lines joined by spaces, paragraphs by blank lines,
/// with rustdoc's escaped brackets (`\[s\]`, a unit) as plain brackets.
fn doc_text(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs {
        if !a.path().is_ident("doc") {
            continue;
        }
        if let Meta::NameValue(nv) = &a.meta
            && let Expr::Lit(ExprLit {
                lit: Lit::Str(s), ..
            }) = &nv.value
        {
            lines.push(s.value().trim().replace("\\[", "[").replace("\\]", "]"));
        }
    }
    let mut out = String::new();
    for l in lines {
        if l.is_empty() {
            if !out.ends_with("\n\n") && !out.is_empty() {
                out.push_str("\n\n");
            }
        } else {
            if !out.is_empty() && !out.ends_with('\n') {
                out.push(' ');
            }
            out.push_str(&l);
        }
    }
    out.trim().to_string()
}

/// The first paragraph of a doc text.
fn first_paragraph(doc: &str) -> String {
    doc.split("\n\n").next().unwrap_or("").trim().to_string()
}

/// A string literal, also when a `macro_rules!` expansion wrapped it in an invisible group.
fn lit_str(e: &Expr) -> Option<&LitStr> {
    match e {
        Expr::Lit(ExprLit {
            lit: Lit::Str(s), ..
        }) => Some(s),
        Expr::Group(g) => lit_str(&g.expr),
        _ => None,
    }
}

/// `Option<T>` -> Some(T).
fn option_inner(ty: &Type) -> Option<&Type> {
    let Type::Path(p) = ty else { return None };
    let seg = p.path.segments.last()?;
    if seg.ident != "Option" {
        return None;
    }
    let syn::PathArguments::AngleBracketed(a) = &seg.arguments else {
        return None;
    };
    match a.args.first()? {
        syn::GenericArgument::Type(t) => Some(t),
        _ => None,
    }
}

#[derive(Default)]
struct ParamAttr {
    default: Option<Expr>,
    unit: Option<LitStr>,
    lo: Option<(Expr, bool)>,
    hi: Option<(Expr, bool)>,
    required: bool,
}

fn parse_param_attr(a: &Attribute) -> syn::Result<ParamAttr> {
    let mut p = ParamAttr::default();
    if matches!(a.meta, Meta::Path(_)) {
        return Ok(p);
    }
    a.parse_nested_meta(|m| {
        let key = m
            .path
            .get_ident()
            .map(|i| i.to_string())
            .unwrap_or_default();
        match key.as_str() {
            "required" => p.required = true,
            "default" => p.default = Some(m.value()?.parse()?),
            "unit" => p.unit = Some(m.value()?.parse()?),
            "min" | "above" => {
                if p.lo.is_some() {
                    return Err(m.error("give one of `min` and `above`"));
                }
                p.lo = Some((m.value()?.parse()?, key == "min"));
            }
            "max" | "below" => {
                if p.hi.is_some() {
                    return Err(m.error("give one of `max` and `below`"));
                }
                p.hi = Some((m.value()?.parse()?, key == "max"));
            }
            _ => {
                return Err(m.error(
                    "expected default = EXPR, unit = \"...\", min / above / max / below = NUMBER, or required",
                ));
            }
        }
        Ok(())
    })?;
    if p.required && p.default.is_some() {
        return Err(syn::Error::new_spanned(
            a,
            "a parameter is either `required` or has a `default`",
        ));
    }
    Ok(p)
}

fn expand_params(mut item: ItemStruct) -> syn::Result<Tokens> {
    let name = item.ident.clone();
    let Fields::Named(fields) = &mut item.fields else {
        return Err(syn::Error::new_spanned(
            &item.ident,
            "#[params] needs a struct with named fields (write `struct Name {}` for none)",
        ));
    };
    let mut infos = Vec::new();
    let mut defaults = Vec::new();
    let mut default_fns = Vec::new();
    let mut any_required = false;
    for f in fields.named.iter_mut() {
        let ident = f.ident.clone().expect("named field");
        let param = f.attrs.iter().position(|a| a.path().is_ident("param"));
        let state = f.attrs.iter().position(|a| a.path().is_ident("state"));
        match (param, state) {
            (Some(_), Some(_)) => {
                return Err(syn::Error::new_spanned(
                    &ident,
                    "a field is either #[param(...)] or #[state]",
                ));
            }
            (None, None) => {
                return Err(syn::Error::new_spanned(
                    &ident,
                    "every field of a #[params] struct is declared with #[param(...)] (read from the scene) or #[state] (computed, not read)",
                ));
            }
            (None, Some(k)) => {
                f.attrs.remove(k);
                f.attrs.push(syn::parse_quote!(#[serde(skip)]));
                defaults.push(quote!(#ident: ::core::default::Default::default()));
                continue;
            }
            (Some(k), None) => {
                let a = f.attrs.remove(k);
                let p = parse_param_attr(&a)?;
                let ty = f.ty.clone();
                let key = ident.to_string();
                let doc = doc_text(&f.attrs);
                if doc.is_empty() {
                    return Err(syn::Error::new_spanned(
                        &ident,
                        "document the parameter: a /// comment saying what it is",
                    ));
                }
                let unit = p.unit.as_ref().map(LitStr::value).unwrap_or_default();
                let optional = option_inner(&ty).is_some();
                let fn_name = format_ident!("__default_{}", ident);
                let bound = |b: &Option<(Expr, bool)>| match b {
                    Some((e, inclusive)) => {
                        quote!(::core::option::Option::Some(::proppant::params::Bound { value: (#e) as f64, inclusive: #inclusive }))
                    }
                    None => quote!(::core::option::Option::None),
                };
                let (lo, hi) = (bound(&p.lo), bound(&p.hi));
                let required = p.required;
                any_required |= required;
                let default_value = if required {
                    quote!(::core::option::Option::None)
                } else {
                    quote!(::core::option::Option::Some(|| ::proppant::params::to_value(&#name::#fn_name())))
                };
                infos.push(quote! {
                    ::proppant::params::ParamInfo {
                        name: #key,
                        doc: #doc,
                        unit: #unit,
                        ty: <#ty as ::proppant::params::ParamValue>::param_type,
                        lo: #lo,
                        hi: #hi,
                        required: #required,
                        default: #default_value,
                    }
                });
                if required {
                    defaults.push(quote!(#ident: ::core::default::Default::default()));
                    continue;
                }
                let expr = match &p.default {
                    Some(e) => quote!(#e),
                    None => quote!(::core::default::Default::default()),
                };
                default_fns.push(quote! {
                    #[doc(hidden)]
                    pub fn #fn_name() -> #ty { #expr }
                });
                defaults.push(quote!(#ident: #name::#fn_name()));
                let path = LitStr::new(&format!("{name}::{fn_name}"), Span::call_site());
                if optional && p.default.is_none() {
                    f.attrs.push(syn::parse_quote!(
                        #[serde(default = #path, skip_serializing_if = "Option::is_none")]
                    ));
                } else {
                    f.attrs.push(syn::parse_quote!(#[serde(default = #path)]));
                }
            }
        }
    }
    let doc = first_paragraph(&doc_text(&item.attrs));
    if doc.is_empty() {
        return Err(syn::Error::new_spanned(
            &item.ident,
            "document the struct: a /// comment saying what it is and which equation it implements",
        ));
    }
    item.attrs.push(syn::parse_quote!(
        #[derive(::proppant::__private::serde::Serialize, ::proppant::__private::serde::Deserialize)]
    ));
    item.attrs.push(syn::parse_quote!(
        #[serde(crate = "::proppant::__private::serde", deny_unknown_fields)]
    ));
    let default_impl = if any_required {
        quote!()
    } else {
        quote! {
            impl ::core::default::Default for #name {
                fn default() -> Self {
                    Self { #(#defaults),* }
                }
            }
        }
    };
    Ok(quote! {
        #item

        impl #name {
            #(#default_fns)*
        }

        impl ::proppant::params::Params for #name {
            const PARAMS: &'static [::proppant::params::ParamInfo] = &[#(#infos),*];
            const DOC: &'static str = #doc;
        }

        impl ::proppant::params::ParamValue for #name {
            fn param_type() -> ::proppant::params::ParamType {
                ::proppant::params::ParamType::Table(<Self as ::proppant::params::Params>::PARAMS)
            }
        }

        #default_impl
    })
}

fn expand_closure(args: Punctuated<Meta, Token![,]>, item: ItemImpl) -> syn::Result<Tokens> {
    let mut tag = None;
    let mut summary = None;
    let mut aliases = Vec::new();
    for m in &args {
        let Meta::NameValue(nv) = m else {
            return Err(syn::Error::new_spanned(
                m,
                "expected tag = \"...\", summary = \"...\" or alias = \"...\"",
            ));
        };
        let Some(s) = lit_str(&nv.value) else {
            return Err(syn::Error::new_spanned(&nv.value, "expected a string"));
        };
        if nv.path.is_ident("tag") {
            tag = Some(s.clone());
        } else if nv.path.is_ident("summary") {
            summary = Some(s.clone());
        } else if nv.path.is_ident("alias") {
            aliases.push(s.clone());
        } else {
            return Err(syn::Error::new_spanned(
                &nv.path,
                "expected tag, summary or alias",
            ));
        }
    }
    let Some(tag) = tag else {
        return Err(syn::Error::new(
            Span::call_site(),
            "#[closure(tag = \"...\")]: the tag is the `type = \"...\"` name in scene files, in snake_case",
        ));
    };
    let tv = tag.value();
    if tv.is_empty()
        || !tv
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return Err(syn::Error::new_spanned(
            &tag,
            "a tag is snake_case: lower-case letters, digits and _",
        ));
    }
    let Some((_, trait_path, _)) = &item.trait_ else {
        return Err(syn::Error::new_spanned(
            &item.self_ty,
            "#[closure] goes on `impl Trait for Type`",
        ));
    };
    let ty = &item.self_ty;
    let summary = match summary {
        Some(s) => quote!(#s),
        None => quote!(<#ty as ::proppant::params::Params>::DOC),
    };
    Ok(quote! {
        const _: () = {
            use ::proppant::__private::typetag;
            #[typetag::serde(name = #tag)]
            #item
        };

        ::proppant::inventory::submit! {
            ::proppant::registry::Entry {
                kind: <dyn #trait_path as ::proppant::registry::ClosureKind>::KIND,
                name: #tag,
                aliases: &[#(#aliases),*],
                summary: #summary,
                params: <#ty as ::proppant::params::Params>::PARAMS,
                default: || {
                    ::proppant::registry::default_table(#tag, <#ty as ::proppant::params::Params>::PARAMS)
                },
                crate_name: ::core::env!("CARGO_PKG_NAME"),
            }
        }
    })
}
