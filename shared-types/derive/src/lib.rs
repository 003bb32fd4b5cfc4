//! `#[derive(Described)]`: the struct a message is declared as becomes its one description.
//!
//! The derive writes two things from the struct and its `#[describe(...)]` attributes: the
//! static [`Record`] (every field's name, meaning, unit, offset, size, shape and role) and the
//! visitors that hand each field's value, or a mutable reference to it, to a form. Every form
//! of a message (JSON, its schema, CSV and trace columns) walks those two and nothing else; see
//! `shared_types::describe` for the attributes and why the description is not serde's.
//!
//! [`Record`]: ../shared_types/describe/struct.Record.html

use proc_macro::TokenStream;
use proc_macro2::TokenStream as Tokens;
use quote::quote;
use syn::spanned::Spanned;
use syn::{parse_macro_input, Data, DeriveInput, Expr, Fields, Ident, LitStr};

/// Derive `shared_types::describe::{Fields, Described}` for a struct with named fields.
#[proc_macro_derive(Described, attributes(describe))]
pub fn derive_described(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    expand(&input)
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}

/// What a field's value means beyond its type.
enum Role {
    Plain,
    Code(Expr),
    Flags(Expr),
    SeqOrNone,
    Local,
    Padding,
}

/// One field and its attributes.
struct FieldSpec {
    ident: Ident,
    ty: syn::Type,
    about: String,
    unit: String,
    short: Option<String>,
    item: String,
    axes: Option<Expr>,
    len: Option<Ident>,
    role: Role,
}

fn expand(input: &DeriveInput) -> syn::Result<Tokens> {
    if !input.generics.params.is_empty() {
        return Err(syn::Error::new(
            input.generics.span(),
            "Described: a message has no generic parameters",
        ));
    }
    let Data::Struct(data) = &input.data else {
        return Err(syn::Error::new(
            input.span(),
            "Described: only structs describe messages",
        ));
    };
    let Fields::Named(named) = &data.fields else {
        return Err(syn::Error::new(
            input.span(),
            "Described: a message's fields have names",
        ));
    };
    let about = struct_about(input)?;
    let specs = named
        .named
        .iter()
        .map(field_spec)
        .collect::<syn::Result<Vec<_>>>()?;
    let name = &input.ident;
    let record_name = name.to_string();
    let fields = specs.iter().map(field_entry);
    let visits = specs.iter().enumerate().map(|(i, s)| visit_call(i, s));
    let visits_mut = specs.iter().enumerate().map(|(i, s)| visit_mut_call(i, s));
    let d = quote!(::shared_types::describe);
    Ok(quote! {
        impl #d::Described for #name {
            const RECORD: &'static #d::Record = &#d::Record {
                name: #record_name,
                about: #about,
                size: ::core::mem::size_of::<Self>(),
                fields: &[#(#fields),*],
            };
        }

        impl #d::Fields for #name {
            fn record(&self) -> &'static #d::Record {
                <Self as #d::Described>::RECORD
            }

            fn visit(&self, f: &mut dyn FnMut(&'static #d::Field, #d::Value<'_>)) {
                let fields = <Self as #d::Described>::RECORD.fields;
                #(#visits)*
            }

            fn visit_mut(&mut self, f: &mut dyn FnMut(&'static #d::Field, #d::ValueMut<'_>)) {
                let fields = <Self as #d::Described>::RECORD.fields;
                #(#visits_mut)*
            }
        }
    })
}

fn struct_about(input: &DeriveInput) -> syn::Result<String> {
    let mut about = String::new();
    for attr in input.attrs.iter().filter(|a| a.path().is_ident("describe")) {
        attr.parse_nested_meta(|meta| {
            if meta.path.is_ident("about") {
                about = meta.value()?.parse::<LitStr>()?.value();
                Ok(())
            } else {
                Err(meta.error("Described: a struct takes only `about = \"...\"`"))
            }
        })?;
    }
    Ok(about)
}

fn field_spec(field: &syn::Field) -> syn::Result<FieldSpec> {
    let ident = field
        .ident
        .clone()
        .ok_or_else(|| syn::Error::new(field.span(), "Described: a field without a name"))?;
    let mut spec = FieldSpec {
        ident,
        ty: field.ty.clone(),
        about: String::new(),
        unit: String::new(),
        short: None,
        item: String::new(),
        axes: None,
        len: None,
        role: Role::Plain,
    };
    for attr in field.attrs.iter().filter(|a| a.path().is_ident("describe")) {
        attr.parse_nested_meta(|meta| {
            let text = |meta: &syn::meta::ParseNestedMeta| -> syn::Result<String> {
                Ok(meta.value()?.parse::<LitStr>()?.value())
            };
            let mut role = |role: Role| {
                if !matches!(spec.role, Role::Plain) {
                    return Err(meta.error("Described: a field has at most one role"));
                }
                spec.role = role;
                Ok(())
            };
            let key = meta.path.get_ident().map(Ident::to_string);
            match key.as_deref() {
                Some("about") => spec.about = text(&meta)?,
                Some("unit") => spec.unit = text(&meta)?,
                Some("short") => spec.short = Some(text(&meta)?),
                Some("item") => spec.item = text(&meta)?,
                Some("axes") => spec.axes = Some(meta.value()?.parse()?),
                Some("len") => spec.len = Some(meta.value()?.parse()?),
                Some("code") => role(Role::Code(meta.value()?.parse()?))?,
                Some("flags") => role(Role::Flags(meta.value()?.parse()?))?,
                Some("seq_or_none") => role(Role::SeqOrNone)?,
                Some("local") => role(Role::Local)?,
                Some("padding") => role(Role::Padding)?,
                _ => {
                    return Err(meta.error(
                        "Described: unknown key (about, unit, short, item, axes, len, code, \
                         flags, seq_or_none, local, padding)",
                    ))
                }
            }
            Ok(())
        })?;
    }
    if spec.axes.is_some() && spec.len.is_some() {
        return Err(syn::Error::new(
            field.span(),
            "Described: `axes` names a number array's components, `len` counts an array of parts; not both",
        ));
    }
    Ok(spec)
}

/// The field's entry in the static record.
fn field_entry(spec: &FieldSpec) -> Tokens {
    let d = quote!(::shared_types::describe);
    let FieldSpec {
        ident,
        ty,
        about,
        unit,
        item,
        ..
    } = spec;
    let name = ident.to_string();
    let short = spec.short.clone().unwrap_or_else(|| name.clone());
    let shape = match (&spec.axes, &spec.len) {
        (Some(axes), _) => quote!(#d::Shape::Components(&#axes)),
        (None, Some(len)) => {
            let len = len.to_string();
            quote!(#d::Shape::counted(<#ty as #d::FieldType>::SHAPE, #len))
        }
        (None, None) => quote!(<#ty as #d::FieldType>::SHAPE),
    };
    let role = match &spec.role {
        Role::Plain => quote!(#d::Role::Plain),
        Role::Code(code) => quote!(#d::Role::Code(&#code)),
        Role::Flags(flags) => quote!(#d::Role::Flags(&#flags)),
        Role::SeqOrNone => quote!(#d::Role::SeqOrNone),
        Role::Local => quote!(#d::Role::Local),
        Role::Padding => quote!(#d::Role::Padding),
    };
    quote! {
        #d::Field {
            name: #name,
            about: #about,
            unit: #unit,
            short: #short,
            item: #item,
            offset: ::core::mem::offset_of!(Self, #ident),
            size: ::core::mem::size_of::<#ty>(),
            shape: #shape,
            role: #role,
        }
    }
}

/// The read visit of one field. Roles that need a particular type name it, so that a code on
/// a float, say, fails to compile instead of being written wrongly.
fn visit_call(index: usize, spec: &FieldSpec) -> Tokens {
    let d = quote!(::shared_types::describe);
    let ident = &spec.ident;
    let value = match (&spec.role, &spec.axes, &spec.len) {
        (Role::Code(_) | Role::Flags(_), _, _) => quote!(#d::Value::U32(self.#ident)),
        (Role::SeqOrNone, _, _) => quote!(#d::Value::U64(self.#ident)),
        (_, Some(_), _) => quote!(#d::Value::Components(&self.#ident)),
        (_, None, Some(len)) => quote! {
            #d::Value::Parts(
                &self.#ident,
                ::core::primitive::usize::try_from(self.#len)
                    .unwrap_or(::core::primitive::usize::MAX)
                    .min(self.#ident.len()),
            )
        },
        _ => quote!(#d::FieldType::value(&self.#ident)),
    };
    quote!(f(&fields[#index], #value);)
}

fn visit_mut_call(index: usize, spec: &FieldSpec) -> Tokens {
    let d = quote!(::shared_types::describe);
    let ident = &spec.ident;
    let value = match (&spec.role, &spec.axes, &spec.len) {
        (Role::Code(_) | Role::Flags(_), _, _) => quote!(#d::ValueMut::U32(&mut self.#ident)),
        (Role::SeqOrNone, _, _) => quote!(#d::ValueMut::U64(&mut self.#ident)),
        (_, Some(_), _) => quote!(#d::ValueMut::Components(&mut self.#ident)),
        (_, None, Some(len)) => {
            quote!(#d::ValueMut::Parts(&mut self.#ident, Some(&mut self.#len)))
        }
        _ => quote!(#d::FieldType::value_mut(&mut self.#ident)),
    };
    quote!(f(&fields[#index], #value);)
}
